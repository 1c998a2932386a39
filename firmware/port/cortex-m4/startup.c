/* Cortex-M4F start-up: vector table, reset handler, weak exception handlers.
 *
 * The reset handler enables the FPU first (CPACR, before any floating-point instruction: with
 * -mfloat-abi=hard the compiler may use s-registers anywhere after that), then copies .data
 * from flash, zeroes .bss, runs the C library's constructors and calls main(). The same file
 * serves the STM32F4 image and the QEMU (mps2-an386) test images; only the linker script and
 * the weak hooks fa_m4_pre_main/fa_m4_exit/fa_m4_fault differ.
 */
#include <stdint.h>

#include "cm4.h"

/* Symbols of the linker scripts (sections.ld). */
extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _estack[];

int main(void);
void __libc_init_array(void);

void Reset_Handler(void);
void fa_m4_default_handler(void);

/* Weak hooks: a test image (qemu.c) replaces them with semihosting versions. */
__attribute__((weak)) void fa_m4_pre_main(void) {}
__attribute__((weak)) void fa_m4_exit(int rc)
{
    (void)rc;
    for (;;) {
        __asm volatile("wfi");
    }
}
__attribute__((weak)) void fa_m4_fault(uint32_t ipsr)
{
    (void)ipsr;
    for (;;) {
    }
}

/* newlib's __libc_init_array calls _init and _fini brackets that crti/crtn normally supply;
 * with -nostartfiles they are ours, and empty. */
void _init(void) {}
void _fini(void) {}

#define FA_HANDLER(name) void name(void) __attribute__((weak, alias("fa_m4_default_handler")))
FA_HANDLER(NMI_Handler);
FA_HANDLER(HardFault_Handler);
FA_HANDLER(MemManage_Handler);
FA_HANDLER(BusFault_Handler);
FA_HANDLER(UsageFault_Handler);
FA_HANDLER(SVC_Handler);
FA_HANDLER(DebugMon_Handler);
FA_HANDLER(PendSV_Handler);
FA_HANDLER(SysTick_Handler);
FA_HANDLER(CAN1_TX_IRQHandler);
FA_HANDLER(CAN1_RX0_IRQHandler);
FA_HANDLER(CAN1_RX1_IRQHandler);
FA_HANDLER(CAN1_SCE_IRQHandler);

/* An entry is the initial stack pointer or a handler; the union keeps C99 -pedantic happy
 * (no object-to-function pointer casts). */
typedef union {
    void (*handler)(void);
    uint32_t *stack;
} fa_vector_t;

#define FA_M4_IRQS 82 /* STM32F405/407 external interrupts */

__attribute__((section(".isr_vector"), used))
const fa_vector_t fa_m4_vectors[16 + FA_M4_IRQS] = {
    [0] = {.stack = _estack},
    [1] = {.handler = Reset_Handler},
    [2] = {.handler = NMI_Handler},
    [3] = {.handler = HardFault_Handler},
    [4] = {.handler = MemManage_Handler},
    [5] = {.handler = BusFault_Handler},
    [6] = {.handler = UsageFault_Handler},
    [11] = {.handler = SVC_Handler},
    [12] = {.handler = DebugMon_Handler},
    [14] = {.handler = PendSV_Handler},
    [15] = {.handler = SysTick_Handler},
    [16 + 19] = {.handler = CAN1_TX_IRQHandler},
    [16 + 20] = {.handler = CAN1_RX0_IRQHandler},
    [16 + 21] = {.handler = CAN1_RX1_IRQHandler},
    [16 + 22] = {.handler = CAN1_SCE_IRQHandler},
    /* the rest stay 0: reserved slots and interrupts this firmware never enables */
};

void fa_m4_default_handler(void)
{
    uint32_t ipsr;
    __asm volatile("mrs %0, ipsr" : "=r"(ipsr));
    fa_m4_fault(ipsr & 0x1FFu);
}

/* Everything after the FPU is on. noinline keeps the compiler from hoisting work above the
 * CPACR write in Reset_Handler. */
__attribute__((noinline, used)) static void fa_m4_start(void)
{
    uint32_t *src = _sidata, *dst = _sdata;
    /* The bounds are linker symbols of one section each: comparing them is the C runtime's job. */
    /* cppcheck-suppress comparePointers */
    while (dst < _edata) *dst++ = *src++;
    /* cppcheck-suppress comparePointers */
    for (dst = _sbss; dst < _ebss; ++dst) *dst = 0u;
    __libc_init_array();
    fa_m4_pre_main();
    fa_m4_exit(main());
}

void Reset_Handler(void)
{
    /* CP10 and CP11 full access (bits 20..23), then make sure the write has taken effect. */
    CM4_SCB_CPACR |= 0xFu << 20;
    __asm volatile("dsb\n\tisb" ::: "memory");
    fa_m4_start();
    for (;;) {
    }
}
