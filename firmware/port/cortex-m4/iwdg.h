/* Register-level driver of the STM32F4 independent watchdog (RM0090, ch. 21): a 12-bit
 * down-counter on the LSI oscillator (17..47 kHz over supply and temperature, datasheet
 * DS8626), prescaler /4 .. /256; once started it cannot be stopped, and a counter that reaches
 * 0 resets the MCU (the drive outputs go to their reset state, the firmware boots and reports
 * FA_FAULT_WATCHDOG from the reset flag).
 *
 * The main loop refreshes it after every step: a loop that stops stepping (SysTick dead, an
 * interrupt storm, a lockup in a fault handler) is reset within the timeout. Every function
 * takes the register block, so the host tests run them on a RAM image of it. */
#ifndef FLEXARM_IWDG_H
#define FLEXARM_IWDG_H

#include <stdint.h>

typedef struct {
    uint32_t kr;  /* 0x00 key (write only)          */
    uint32_t pr;  /* 0x04 prescaler, 0..6 = /4../256 */
    uint32_t rlr; /* 0x08 reload, 0..0xFFF           */
    uint32_t sr;  /* 0x0C status: PVU, RVU (busy)    */
} iwdg_regs_t;

#define IWDG_BASE 0x40003000u
#define IWDG ((volatile iwdg_regs_t *)(uintptr_t)IWDG_BASE)

#define IWDG_KEY_RELOAD 0xAAAAu
#define IWDG_KEY_ACCESS 0x5555u
#define IWDG_KEY_START  0xCCCCu
#define IWDG_SR_PVU (1u << 0)
#define IWDG_SR_RVU (1u << 1)

#define IWDG_LSI_MIN_HZ 17000u
#define IWDG_LSI_MAX_HZ 47000u

typedef struct {
    uint32_t pr;  /* prescaler code: divide by 4 << pr */
    uint32_t rlr; /* reload: (rlr + 1) counts to reset */
} iwdg_timing_t;

/* The shortest timeout that still lasts at least bound_us at the fastest LSI (lsi_max_hz):
 * the smallest prescaler whose counter holds it. 0, or -1 when bound_us is 0 or beyond the
 * counter (4096 x 256 counts). */
int iwdg_timing(uint32_t bound_us, uint32_t lsi_max_hz, iwdg_timing_t *t);

/* Timeout of a timing at LSI frequency lsi_hz (us, rounded down). */
uint32_t iwdg_timeout_us(const iwdg_timing_t *t, uint32_t lsi_hz);

/* Start the watchdog (which also starts the LSI), unlock, program prescaler and reload after
 * the busy flags clear (each wait bounded by spin polls), reload the counter. 0, or -1 when a
 * busy flag did not clear (the watchdog then runs on its reset timing, /4 x 4096: 349 ms at
 * 47 kHz). */
int iwdg_start(volatile iwdg_regs_t *r, const iwdg_timing_t *t, uint32_t spin);

static inline void iwdg_refresh(volatile iwdg_regs_t *r)
{
    r->kr = IWDG_KEY_RELOAD;
}

#endif
