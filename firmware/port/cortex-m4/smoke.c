/* Smoke test of the STM32F4 image itself under QEMU's netduinoplus2 (an STM32F405: the same
 * flash and SRAM map as stm32f4.ld). main.c built with -DFA_M4_SMOKE_STEPS=N runs N control
 * steps; these Unity checks then report over semihosting (the hooks of qemu.c open the handles
 * before main and pass the exit status to QEMU).
 *
 * QEMU 7.2 emulates neither the RCC's PLL nor the bxCAN: the image runs on its HSI fallback,
 * CAN init reports no acknowledge, and a scripted host stands in for the bus at the port
 * (main.c's recv/send): a SENSORS frame every step (carriage at rest, no load), then CONTROL
 * set-mode (feed-forward, or IDENT in the second image), arm and start. What this shows on the
 * target: vector table and reset
 * path (FPU, .data, .bss), the tables read through the directory in their flash sector and
 * accepted by the core's boot check, SysTick at the tables' period, the feed-forward streamed
 * from flash into COMMAND frames, the stack's high-water mark on that path, the IWDG's timing
 * and that the longest legitimate gap between two steps (a CLEAR_FAULT's table check, on the
 * HSI) stays below it. QEMU has no IWDG (its writes are ignored, its status reads 0). */
#include <float.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "cm4.h"
#include "fa_tables.h"
#include "flexarm.h"
#include "image.h"
#include "iwdg.h"
#include "unity.h"

/* The law of the run: feed-forward (1), or the identification run (4) with
 * -DFA_M4_SMOKE_MODE=4 (the second smoke image: the excitation from the IDENT table in flash). */
#ifndef FA_M4_SMOKE_MODE
#define FA_M4_SMOKE_MODE 1u
#endif
#define SMOKE_MODE_STEP 3u  /* CONTROL set_mode */
#define SMOKE_ARM_STEP 4u   /* CONTROL arm (sensors have arrived by then) */
#define SMOKE_START_STEP 5u /* CONTROL start: run step 0 is this step */

extern const fa_table_t *const fa_tables[FA_TABLE_COUNT];
extern const char __fa_tables_start[], __fa_tables_end[];

static const fa_ctrl_t *ctrl;
static const fa_m4_status_t *status;
static uint32_t stack_used;

/* scripted host */
static uint32_t now_step;
static int sensors_due, control_due;
static uint8_t sensor_seq, control_seq;
static uint32_t commands, last_command_step;
static fa_frame_t last_command;

extern uint32_t _sstack[], _estack[];
#define PAINT 0xA5C3A5C3u

/* Paint the free stack before main (constructors run from the reset path, on a shallow
 * stack), so the report can find the deepest word the image ever wrote. */
__attribute__((constructor)) static void paint_stack(void)
{
    uint32_t sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (uint32_t *p = _sstack; (uintptr_t)p < sp - 64u; ++p) *p = PAINT;
}

static uint32_t stack_high_water(void)
{
    const uint32_t *p = _sstack;
    /* _sstack and _estack are the linker's bounds of the one stack region */
    /* cppcheck-suppress comparePointers */
    while (p < _estack && *p == PAINT) ++p;
    return (uint32_t)((uintptr_t)_estack - (uintptr_t)p);
}

void fa_m4_smoke_step(uint32_t steps)
{
    now_step = steps;
    sensors_due = 1;
    control_due = steps == SMOKE_MODE_STEP || steps == SMOKE_ARM_STEP || steps == SMOKE_START_STEP;
}

int fa_m4_smoke_recv(fa_frame_t *f)
{
    if (control_due) {
        struct flexarm_control_t m = {0u, 0u, 0u};
        control_due = 0;
        m.request = now_step == SMOKE_MODE_STEP ? 5u : now_step == SMOKE_ARM_STEP ? 1u : 2u;
        m.control_mode = FA_M4_SMOKE_MODE;
        m.control_seq = ++control_seq;
        f->id = FLEXARM_CONTROL_FRAME_ID;
        f->dlc = (uint8_t)flexarm_control_pack(f->data, &m, sizeof f->data);
        return 1;
    }
    if (sensors_due) {
        struct flexarm_sensors_t m = {0, 0, 0, 0, 0u};
        sensors_due = 0;
        m.sensor_seq = ++sensor_seq;
        f->id = FLEXARM_SENSORS_FRAME_ID;
        f->dlc = (uint8_t)flexarm_sensors_pack(f->data, &m, sizeof f->data);
        return 1;
    }
    return 0;
}

void fa_m4_smoke_sent(const fa_frame_t *f)
{
    if (f->id != FLEXARM_COMMAND_FRAME_ID) return;
    commands++;
    last_command = *f;
    last_command_step = now_step;
}

void setUp(void) {}
void tearDown(void) {}

static void test_tables_pass_the_boot_check_from_flash(void)
{
    TEST_ASSERT_NOT_NULL(ctrl->model);
    TEST_ASSERT_EQUAL_PTR(fa_tables[FA_TABLE_MODEL - 1]->data, ctrl->model);
    TEST_ASSERT_EQUAL_UINT32(1000u, ctrl->period_us);
}

static void test_runs_its_mode_without_fault(void)
{
    TEST_ASSERT_EQUAL_INT(FA_FAULT_NONE, ctrl->sup.fault);
    TEST_ASSERT_EQUAL_INT(FA_STATE_RUNNING, ctrl->sup.state);
    TEST_ASSERT_EQUAL_INT(FA_M4_SMOKE_MODE, ctrl->sup.mode);
    TEST_ASSERT_EQUAL_UINT32(status->steps - SMOKE_START_STEP, ctrl->run_step);
}

#if FA_M4_SMOKE_MODE == 4
static void test_commands_carry_the_excitation_from_flash(void)
{
    /* one COMMAND per step; the carriage stays at its start (the scripted encoder reads 0), so
     * the hold adds nothing and the last one is the IDENT table's row of its run step, as
     * stored (Q15), within the COMMAND's 1 mV */
    struct flexarm_command_t m;
    const fa_table_t *e = fa_tables[FA_TABLE_IDENT - 1];
    uint32_t row = (last_command_step - SMOKE_START_STEP) % e->rows;
    float want, got;
    TEST_ASSERT_EQUAL_UINT32(status->steps, commands);
    TEST_ASSERT_EQUAL_INT(0, flexarm_command_unpack(&m, last_command.data, last_command.dlc));
    TEST_ASSERT_TRUE(e->format == FA_FORMAT_Q15);
    want = e->scale * (float)((const int16_t *)e->data)[row] * (1.0f / 32768.0f);
    got = flexarm_command_armature_voltage_decode(m.armature_voltage);
    printf("smoke: COMMAND %.4f V at run step %lu, IDENT excitation %.6f V\n", (double)got,
           (unsigned long)(last_command_step - SMOKE_START_STEP), (double)want);
    TEST_ASSERT_TRUE(want > 0.005f || want < -0.005f); /* not a trivial zero */
    TEST_ASSERT_FLOAT_WITHIN(0.0005f + 1e-6f, want - ctrl->model->ident_kd * ctrl->obs.x[ctrl->n], got);
}
#else
static void test_commands_carry_the_feed_forward_from_flash(void)
{
    /* one COMMAND per step; the last one is u_ff at the middle of its run step (step - start),
     * the linear interpolation of the two samples around it */
    struct flexarm_command_t m;
    const fa_table_t *u = fa_tables[FA_TABLE_U_FF - 1];
    uint32_t row = last_command_step - SMOKE_START_STEP;
    TEST_ASSERT_EQUAL_UINT32(status->steps, commands);
    TEST_ASSERT_EQUAL_INT(0, flexarm_command_unpack(&m, last_command.data, last_command.dlc));
    TEST_ASSERT_TRUE(row + 1u < u->rows && u->format == FA_FORMAT_F32);
    const float *d = (const float *)u->data;
    float want = 0.5f * (d[row] + d[row + 1u]);
    float got = flexarm_command_armature_voltage_decode(m.armature_voltage);
    printf("smoke: COMMAND %.4f V at run step %lu, u_ff %.6f V\n", (double)got,
           (unsigned long)row, (double)want);
    TEST_ASSERT_TRUE(want > 0.005f); /* the pre-actuation has started: not a trivial zero */
    /* 1 mV codes, the rounding error carried to the next step: within one code of u_ff */
    TEST_ASSERT_FLOAT_WITHIN(0.001f + 4.0f * FLT_EPSILON, want, got);
}
#endif

static void test_systick_runs_at_the_table_period(void)
{
    /* every tick ran one step (none skipped), and the port clock agrees with the ticks */
    TEST_ASSERT_EQUAL_UINT32(status->steps, status->ticks);
    TEST_ASSERT_EQUAL_UINT32(0u, ctrl->deadline_misses);
    uint64_t expect = (uint64_t)status->ticks * ctrl->period_us;
    TEST_ASSERT_TRUE(status->now_us >= expect && status->now_us < expect + ctrl->period_us);
}

static void test_stack_stays_within_a_quarter_of_its_reserve(void)
{
    uint32_t reserve = (uint32_t)((uintptr_t)_estack - (uintptr_t)_sstack);
    printf("smoke: stack high-water %lu of %lu B (boot, table check, feed-forward steps)\n",
           (unsigned long)stack_used, (unsigned long)reserve);
    TEST_ASSERT_TRUE(stack_used > 0u);
    TEST_ASSERT_TRUE(stack_used < reserve / 4u);
}

/* SysTick counts per executed instruction under QEMU's -icount (virtual time advances per
 * instruction): time a loop of known length with interrupts off, retry if the counter wrapped. */
static float counts_per_instruction(void)
{
    for (;;) {
        uint32_t n = 1000u, c0, c1, csr;
        __asm volatile("cpsid i" ::: "memory");
        (void)CM4_SYST_CSR; /* reading clears COUNTFLAG */
        c0 = CM4_SYST_CVR;
        __asm volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc"); /* 2 per turn */
        c1 = CM4_SYST_CVR;
        csr = CM4_SYST_CSR;
        __asm volatile("cpsie i" ::: "memory");
        if (!(csr & CM4_SYST_CSR_COUNTFLAG) && c0 > c1) return (float)(c0 - c1) / 2000.0f;
    }
}

static void test_a_step_fits_the_period_even_on_the_hsi(void)
{
    /* instructions of the last poll + fa_step (running, the smoke's mode, n = 3 model); on a
     * Cortex-M4 at 0 wait states about one cycle each, a few more from flash wait states */
    float cpi = counts_per_instruction();
    TEST_ASSERT_TRUE(cpi > 0.0f);
    TEST_ASSERT_TRUE(status->last_step_counts > 0u);
    float instructions = (float)status->last_step_counts / cpi;
    printf("smoke: one poll + step = %.0f instructions (mode %u; %.1f %% of 1 ms at 168 MHz, "
           "%.1f %% at the 16 MHz HSI, one cycle per instruction)\n", (double)instructions, FA_M4_SMOKE_MODE,
           (double)(instructions / 1680.0f), (double)(instructions / 160.0f));
    TEST_ASSERT_TRUE(instructions < 0.5f * 16000.0f);
}

static void test_iwdg_timing_brackets_its_bound(void)
{
    iwdg_timing_t t = {status->iwdg_pr, status->iwdg_rlr};
    uint32_t shortest = iwdg_timeout_us(&t, IWDG_LSI_MAX_HZ), longest = iwdg_timeout_us(&t, IWDG_LSI_MIN_HZ);
    printf("smoke: IWDG /%lu, reload %lu: %lu us at 47 kHz .. %lu us at 17 kHz\n",
           (unsigned long)(4u << t.pr), (unsigned long)t.rlr, (unsigned long)shortest, (unsigned long)longest);
    TEST_ASSERT_EQUAL_INT(0, status->iwdg_rc);
    TEST_ASSERT_EQUAL_INT(0, status->iwdg_reset);
    TEST_ASSERT_TRUE(shortest >= 200000u && shortest < 201000u);
    TEST_ASSERT_TRUE(longest < 560000u);
}

static void test_table_check_fits_under_the_iwdg_on_the_hsi(void)
{
    /* a CLEAR_FAULT of a table fault re-runs the boot check inside the loop: instructions of
     * one full check of the flash tables, at up to two cycles each (byte and word loads of the
     * CRC loop from flash at 0 wait states), within the IWDG's shortest timeout on the HSI */
    static fa_table_set_t set;
    const fa_table_region_t region = {__fa_tables_start, __fa_tables_end};
    float cpi = counts_per_instruction();
    uint64_t t0 = ctrl->port.now_us(NULL), t1;
    TEST_ASSERT_EQUAL_INT(FA_FAULT_NONE, fa_tables_check(fa_tables, FA_TABLE_COUNT, &region, &set));
    t1 = ctrl->port.now_us(NULL);
    float counts = (float)(t1 - t0) * (float)(CM4_SYST_RVR + 1u) / (float)ctrl->period_us;
    float instructions = counts / cpi;
    printf("smoke: table check = %.0f instructions (%.1f ms at the 16 MHz HSI)\n",
           (double)instructions, (double)(instructions / 16000.0f));
    TEST_ASSERT_TRUE(instructions > 1000.0f);
    iwdg_timing_t t = {status->iwdg_pr, status->iwdg_rlr};
    TEST_ASSERT_TRUE(2.0f * instructions < (float)iwdg_timeout_us(&t, IWDG_LSI_MAX_HZ) * 16.0f);
}

static void test_clock_fallback_and_can_without_acknowledge(void)
{
    TEST_ASSERT_EQUAL_UINT32(16000000u, status->core_hz); /* HSI: QEMU has no PLL */
    TEST_ASSERT_EQUAL_INT(-2, status->can_rc);            /* no bxCAN in QEMU */
}

void fa_m4_smoke(const fa_ctrl_t *c, const fa_m4_status_t *s)
{
    stack_used = stack_high_water(); /* before the report's own (printf) stack use */
    ctrl = c;
    status = s;
    UNITY_BEGIN();
    RUN_TEST(test_tables_pass_the_boot_check_from_flash);
    RUN_TEST(test_runs_its_mode_without_fault);
#if FA_M4_SMOKE_MODE == 4
    RUN_TEST(test_commands_carry_the_excitation_from_flash);
#else
    RUN_TEST(test_commands_carry_the_feed_forward_from_flash);
#endif
    RUN_TEST(test_systick_runs_at_the_table_period);
    RUN_TEST(test_stack_stays_within_a_quarter_of_its_reserve);
    RUN_TEST(test_a_step_fits_the_period_even_on_the_hsi);
    RUN_TEST(test_iwdg_timing_brackets_its_bound);
    RUN_TEST(test_table_check_fits_under_the_iwdg_on_the_hsi);
    RUN_TEST(test_clock_fallback_and_can_without_acknowledge);
    exit(UNITY_END());
}
