/* Smoke test of the STM32F4 image itself under QEMU's netduinoplus2 (an STM32F405: the same
 * flash and SRAM map as stm32f4.ld). main.c built with -DFA_M4_SMOKE_STEPS=N calls
 * fa_m4_smoke after N control steps; these Unity checks then report over semihosting (the
 * hooks of qemu.c open the handles before main and pass the exit status to QEMU).
 *
 * What QEMU can show: the vector table and reset path (FPU on, .data/.bss), the tables read
 * through the directory in their flash sector and accepted by the core's boot check, SysTick at
 * the tables' period, the port clock. What it cannot: QEMU 7.2 emulates neither the RCC's PLL
 * nor the bxCAN, so the image runs on its HSI fallback and CAN init reports no acknowledge. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "image.h"
#include "unity.h"

static const fa_ctrl_t *ctrl;
static const fa_m4_status_t *status;
static uint32_t stack_used;

extern uint32_t _sstack[], _estack[];
#define PAINT 0xA5C3A5C3u

/* Paint the free stack before main (constructors run from the reset path, on a shallow
 * stack), so the smoke report can find the deepest word the image ever wrote. */
__attribute__((constructor)) static void paint_stack(void)
{
    uint32_t sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (uint32_t *p = _sstack; (uintptr_t)p < sp - 64u; ++p) *p = PAINT;
}

static uint32_t stack_high_water(void)
{
    const uint32_t *p = _sstack;
    while (p < _estack && *p == PAINT) ++p;
    return (uint32_t)((uintptr_t)_estack - (uintptr_t)p);
}

void setUp(void) {}
void tearDown(void) {}

static void test_tables_pass_the_boot_check_from_flash(void)
{
    TEST_ASSERT_NOT_NULL(ctrl->model);
    TEST_ASSERT_NOT_EQUAL(FA_FAULT_TABLE_CRC, ctrl->sup.fault);
    TEST_ASSERT_NOT_EQUAL(FA_FAULT_TABLE_SCHEMA, ctrl->sup.fault);
    TEST_ASSERT_EQUAL_UINT32(1000u, ctrl->period_us);
}

static void test_idle_without_a_bus(void)
{
    /* no host on the bus: nothing arms the controller, so it waits in idle */
    TEST_ASSERT_EQUAL_INT(FA_STATE_IDLE, ctrl->sup.state);
    TEST_ASSERT_EQUAL_UINT32(status->steps, ctrl->step);
}

static void test_systick_runs_at_the_table_period(void)
{
    /* every tick ran one step (none skipped), and the port clock agrees with the ticks */
    TEST_ASSERT_EQUAL_UINT32(status->steps, status->ticks);
    uint64_t expect = (uint64_t)status->ticks * ctrl->period_us;
    TEST_ASSERT_TRUE(status->now_us >= expect && status->now_us < expect + ctrl->period_us);
}

static void test_stack_stays_within_a_quarter_of_its_reserve(void)
{
    uint32_t reserve = (uint32_t)((uintptr_t)_estack - (uintptr_t)_sstack);
    printf("smoke: stack high-water %lu of %lu B (boot, table check, idle steps)\n",
           (unsigned long)stack_used, (unsigned long)reserve);
    TEST_ASSERT_TRUE(stack_used > 0u);
    TEST_ASSERT_TRUE(stack_used < reserve / 4u);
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
    RUN_TEST(test_idle_without_a_bus);
    RUN_TEST(test_systick_runs_at_the_table_period);
    RUN_TEST(test_stack_stays_within_a_quarter_of_its_reserve);
    RUN_TEST(test_clock_fallback_and_can_without_acknowledge);
    exit(UNITY_END());
}
