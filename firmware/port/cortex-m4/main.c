/* flexarm on an STM32F405/407: clocks, CAN1 on PB8 (RX) / PB9 (TX), SysTick at the loop
 * period of the tables, and the core (fa_init, fa_poll, fa_step) in the main loop.
 *
 * Clock: HSE (FA_HSE_HZ, default 8 MHz) -> PLL -> 168 MHz core, APB1 42 MHz (bxCAN). When the
 * crystal does not start the core stays on the 16 MHz HSI (APB1 16 MHz) and runs the same code
 * slower; the CAN timing is computed from whichever clock runs.
 *
 * The tables are read through the directory at the start of section .fa_tables (address fixed
 * by stm32f4.ld), so a table sector flashed from `flexarm tables --hex` replaces them without
 * relinking the code; the core checks every CRC at boot and will not arm on a mismatch, and
 * every header and its data must lie inside that section (an erased sector's 0xFFFFFFFF
 * pointers are a table fault, not a bus fault).
 *
 * Watchdogs: fa_watchdog runs after every SysTick wake-up, before the step (a step later than
 * the core's bound, 10 periods, faults and sends 0 V); the IWDG, refreshed after every step,
 * resets the MCU when the loop stops stepping for FA_M4_IWDG_US or more (200 ms at the
 * fastest LSI, 47 kHz; at most 553 ms at the slowest, 17 kHz). That bound lies above the
 * longest legitimate gap between two steps, the table check a CLEAR_FAULT of a table fault
 * re-runs (0.88 M instructions on the default tables, 55 ms at one cycle each on the 16 MHz
 * HSI: smoke.c measures it). After an IWDG reset the firmware boots into FA_FAULT_WATCHDOG. */
#include <stdint.h>

#include "bxcan.h"
#include "controller.h"
#include "flexarm.h" /* generated CAN codec: frame ids */
#include "image.h"
#include "iwdg.h"
#include "stm32f4.h"

#ifndef FA_HSE_HZ
#define FA_HSE_HZ 8000000u
#endif
#ifndef FA_CAN_BITRATE
#define FA_CAN_BITRATE 1000000u
#endif
#define FA_HSI_HZ 16000000u
#define FA_SPIN 1000000u /* bound of every busy wait on the hardware */
#ifndef FA_M4_IWDG_US
#define FA_M4_IWDG_US 200000u
#endif

extern const fa_table_t *const fa_tables[FA_TABLE_COUNT];
extern const char __fa_tables_start[], __fa_tables_end[];

static fa_ctrl_t ctrl;
static bxcan_ring_t can_rx;
static uint32_t core_hz = FA_HSI_HZ, apb1_hz = FA_HSI_HZ;
static volatile uint32_t ticks;       /* SysTick periods since start */
static uint32_t tick_us = 1000u;      /* SysTick period */
static uint32_t tick_cycles = 16000u; /* ... in SysTick clocks */
static uint32_t systick_hz = FA_HSI_HZ;

/* HSE -> PLL (VCO 336 MHz from 1 MHz in) -> 168 MHz; 5 flash wait states at 3.3 V. */
static void clock_init(void)
{
    RCC_APB1ENR |= RCC_APB1ENR_PWREN;
    PWR_CR |= PWR_CR_VOS;
    RCC_CR |= RCC_CR_HSEON;
    uint32_t spin = FA_SPIN;
    while (!(RCC_CR & RCC_CR_HSERDY)) {
        if (spin-- == 0u) return; /* no crystal: stay on HSI */
    }
    uint32_t m = FA_HSE_HZ / 1000000u;
    /* every PLL field written out, P = 2 included (its code is 0) */
    /* cppcheck-suppress badBitmaskCheck */
    RCC_PLLCFGR = RCC_PLLCFGR_SRC_HSE | m | (336u << 6) | (0u << 16) /* P = 2 */ | (7u << 24);
    RCC_CR |= RCC_CR_PLLON;
    spin = FA_SPIN;
    while (!(RCC_CR & RCC_CR_PLLRDY)) {
        if (spin-- == 0u) return;
    }
    /* wait states and bus prescalers first, then switch the system clock to the PLL */
    FLASH_ACR = FLASH_ACR_LATENCY_5WS | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
    RCC_CFGR = (RCC_CFGR & ~0xFCF0u) | RCC_CFGR_PPRE1_DIV4 | RCC_CFGR_PPRE2_DIV2; /* AHB /1 */
    RCC_CFGR = (RCC_CFGR & ~3u) | RCC_CFGR_SW_PLL;
    spin = FA_SPIN;
    while ((RCC_CFGR & (3u << 2)) != RCC_CFGR_SWS_PLL) {
        if (spin-- == 0u) return;
    }
    core_hz = 168000000u;
    apb1_hz = 42000000u;
}

/* PB8 = CAN1_RX, PB9 = CAN1_TX: alternate function 9, high speed, pull-up on RX. */
static void can_pins_init(void)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOBEN;
    GPIOB_MODER = (GPIOB_MODER & ~(0xFu << 16)) | (0xAu << 16);
    GPIOB_OSPEEDR |= 0xFu << 16;
    GPIOB_PUPDR = (GPIOB_PUPDR & ~(0xFu << 16)) | (0x1u << 16);
    GPIOB_AFRH = (GPIOB_AFRH & ~0xFFu) | 0x99u;
}

static int can_init(void)
{
    static const uint16_t ids[] = {FLEXARM_SYNC_FRAME_ID, FLEXARM_SENSORS_FRAME_ID,
                                   FLEXARM_CONTROL_FRAME_ID};
    bxcan_timing_t t;
    RCC_APB1ENR |= RCC_APB1ENR_CAN1EN;
    can_pins_init();
    if (bxcan_timing(apb1_hz, FA_CAN_BITRATE, &t) != 0) return -1;
    int rc = bxcan_init(BXCAN1, &t, ids, sizeof ids / sizeof ids[0], FA_SPIN);
    cm4_irq_priority(IRQ_CAN1_RX0, 0x40u);
    cm4_irq_enable(IRQ_CAN1_RX0);
    return rc;
}

/* SysTick every `period_us`: processor clock if the reload fits 24 bits, else clock / 8. */
static void systick_init(uint32_t period_us)
{
    uint64_t cycles = (uint64_t)core_hz * period_us / 1000000u;
    uint32_t src = CM4_SYST_CSR_CLKSOURCE;
    systick_hz = core_hz;
    if (cycles > 0x1000000u) {
        cycles /= 8u;
        src = 0u;
        systick_hz = core_hz / 8u;
    }
    if (cycles > 0x1000000u) cycles = 0x1000000u;
    tick_us = period_us;
    tick_cycles = (uint32_t)cycles;
    CM4_SYST_RVR = tick_cycles - 1u;
    CM4_SYST_CVR = 0u;
    CM4_SCB_SHPR3 = (CM4_SCB_SHPR3 & 0x00FFFFFFu) | (0x80u << 24); /* below CAN RX */
    CM4_SYST_CSR = src | CM4_SYST_CSR_TICKINT | CM4_SYST_CSR_ENABLE;
}

void SysTick_Handler(void) { ticks++; }

void CAN1_RX0_IRQHandler(void) { bxcan_rx_isr(BXCAN1, &can_rx); }

/* Monotonic microseconds: whole periods from the tick count, the fraction from the counter
 * (which counts down); re-read when a tick happened in between. */
static uint64_t now_us(void *user)
{
    (void)user;
    uint32_t t0, cvr;
    do {
        t0 = ticks;
        cvr = CM4_SYST_CVR;
    } while (t0 != ticks);
    uint32_t done = tick_cycles - 1u - cvr;
    return (uint64_t)t0 * tick_us + (uint64_t)done * 1000000u / systick_hz;
}

static int port_send(void *user, const fa_frame_t *f)
{
    (void)user;
#ifdef FA_M4_SMOKE_STEPS
    fa_m4_smoke_sent(f);
#endif
    return bxcan_send(BXCAN1, f) == 0 ? 0 : -1;
}

static int port_recv(void *user, fa_frame_t *f)
{
    (void)user;
#ifdef FA_M4_SMOKE_STEPS
    if (fa_m4_smoke_recv(f)) return 1;
#endif
    return bxcan_recv(BXCAN1, &can_rx, f);
}

int main(void)
{
    static const fa_port_t port = {NULL, port_send, port_recv, now_us};
    const fa_table_region_t region = {__fa_tables_start, __fa_tables_end};
    fa_m4_status_t status = {0, 0u, 0u, 0u, 0u, 0u, 0u, 0, 0, 0u, 0u};
    iwdg_timing_t wd;
    clock_init();
    status.can_rc = can_init(); /* a CAN that does not start shows as missing sensors */
    fa_init_in(&ctrl, &port, fa_tables, FA_TABLE_COUNT, 0, &region);
    status.iwdg_reset = (RCC_CSR & RCC_CSR_IWDGRSTF) != 0u;
    RCC_CSR |= RCC_CSR_RMVF; /* clear the reset flags for the next boot */
    if (status.iwdg_reset) fa_sup_fault(&ctrl.sup, FA_FAULT_WATCHDOG);
    systick_init(ctrl.period_us != 0u ? ctrl.period_us : 1000u);
    status.iwdg_rc = iwdg_timing(FA_M4_IWDG_US, IWDG_LSI_MAX_HZ, &wd);
    if (status.iwdg_rc == 0) status.iwdg_rc = iwdg_start(IWDG, &wd, FA_SPIN);
    status.iwdg_pr = wd.pr;
    status.iwdg_rlr = wd.rlr;
    status.core_hz = core_hz;
    status.apb1_hz = apb1_hz;
    uint32_t done = ticks;
    for (;;) {
        while (ticks == done) __asm volatile("wfi");
        done = ticks; /* after an overrun, skip the missed releases (the core counts misses) */
#ifdef FA_M4_SMOKE_STEPS
        fa_m4_smoke_step(status.steps);
#endif
        uint32_t cvr0 = CM4_SYST_CVR;
        (void)fa_watchdog(&ctrl, now_us(NULL));
        (void)fa_poll(&ctrl, BXCAN_RING);
        fa_step(&ctrl, (uint64_t)done * tick_us);
        iwdg_refresh(IWDG);
        uint32_t cvr1 = CM4_SYST_CVR;
        /* SysTick counts down; a step that fits its period did not wrap */
        /* cvr0 and cvr1 are two reads of a running counter, not one value */
        /* cppcheck-suppress duplicateValueTernary */
        status.last_step_counts = ticks == done ? cvr0 - cvr1 : 0u;
        status.steps++;
#ifdef FA_M4_SMOKE_STEPS
        if (status.steps == FA_M4_SMOKE_STEPS) {
            status.ticks = ticks;
            status.now_us = now_us(NULL);
            fa_m4_smoke(&ctrl, &status);
        }
#endif
    }
}
