/* Cortex-M4 core registers the port uses (ARMv7-M architecture reference, B3.2): SCB, SysTick,
 * NVIC. Addresses are architectural, the same on every Cortex-M4. */
#ifndef FLEXARM_CM4_H
#define FLEXARM_CM4_H

#include <stdint.h>

#define CM4_REG(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

#define CM4_SCB_CPACR   CM4_REG(0xE000ED88u) /* coprocessor access (FPU: CP10, CP11) */
#define CM4_SCB_AIRCR   CM4_REG(0xE000ED0Cu) /* reset control */
#define CM4_SCB_SHPR3   CM4_REG(0xE000ED20u) /* SysTick / PendSV priorities */

#define CM4_SYST_CSR    CM4_REG(0xE000E010u) /* SysTick control and status */
#define CM4_SYST_RVR    CM4_REG(0xE000E014u) /* reload value (24 bit) */
#define CM4_SYST_CVR    CM4_REG(0xE000E018u) /* current value */
#define CM4_SYST_CSR_ENABLE    (1u << 0)
#define CM4_SYST_CSR_TICKINT   (1u << 1)
#define CM4_SYST_CSR_CLKSOURCE (1u << 2)     /* 1: processor clock */
#define CM4_SYST_CSR_COUNTFLAG (1u << 16)

#define CM4_NVIC_ISER(n) CM4_REG(0xE000E100u + 4u * (n))
#define CM4_NVIC_IPR(n)  (*(volatile uint8_t *)(uintptr_t)(0xE000E400u + (n)))

static inline void cm4_irq_enable(unsigned irq) { CM4_NVIC_ISER(irq / 32u) = 1u << (irq % 32u); }
static inline void cm4_irq_priority(unsigned irq, uint8_t prio) { CM4_NVIC_IPR(irq) = prio; }

#endif
