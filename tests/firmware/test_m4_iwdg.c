/* The Cortex-M4 port's IWDG driver against RM0090's register layout, on a RAM image of the
 * register block (host and QEMU; QEMU's STM32F405 has no IWDG): timing from the bound over the
 * LSI's 17..47 kHz, prescaler and reload programmed, the reload key written last, and a busy
 * flag that never clears ending in -1 without programming. The driver source is compiled into
 * this file so the core's generic test rules build it. */
#include "unity.h"

#include "../../firmware/port/cortex-m4/iwdg.c"

#include <string.h>

static iwdg_regs_t regs;
#define WD ((volatile iwdg_regs_t *)&regs)

void setUp(void) { memset(&regs, 0, sizeof regs); }
void tearDown(void) {}

static void test_timing_is_the_shortest_that_holds_the_bound_at_the_fastest_lsi(void)
{
    static const uint32_t bounds[] = {125u, 1000u, 10000u, 100000u, 349000u, 1000000u, 22000000u};
    for (unsigned i = 0; i < sizeof bounds / sizeof bounds[0]; ++i) {
        iwdg_timing_t t = {9u, 9u};
        TEST_ASSERT_EQUAL_INT(0, iwdg_timing(bounds[i], IWDG_LSI_MAX_HZ, &t));
        TEST_ASSERT_TRUE(t.pr <= 6u && t.rlr <= 0xFFFu);
        /* long enough at 47 kHz, and one count shorter would not be */
        TEST_ASSERT_TRUE(iwdg_timeout_us(&t, IWDG_LSI_MAX_HZ) >= bounds[i]);
        if (t.rlr > 0u) {
            iwdg_timing_t less = {t.pr, t.rlr - 1u};
            TEST_ASSERT_TRUE(iwdg_timeout_us(&less, IWDG_LSI_MAX_HZ) < bounds[i]);
        }
        /* the smallest prescaler: the next smaller one would overflow the 12-bit reload */
        if (t.pr > 0u) TEST_ASSERT_TRUE((t.rlr + 1u) * 2u > 4096u);
    }
}

static void test_timing_of_100_ms(void)
{
    /* 100 ms at 47 kHz: /4 needs 1175 counts */
    iwdg_timing_t t = {0u, 0u};
    TEST_ASSERT_EQUAL_INT(0, iwdg_timing(100000u, IWDG_LSI_MAX_HZ, &t));
    TEST_ASSERT_EQUAL_UINT32(0u, t.pr);
    TEST_ASSERT_EQUAL_UINT32(1174u, t.rlr);
    TEST_ASSERT_EQUAL_UINT32(276470u, iwdg_timeout_us(&t, IWDG_LSI_MIN_HZ)); /* 1175 x 4 / 17 kHz */
}

static void test_timing_refuses_zero_and_too_long(void)
{
    iwdg_timing_t t = {0u, 0u};
    TEST_ASSERT_EQUAL_INT(-1, iwdg_timing(0u, IWDG_LSI_MAX_HZ, &t));
    TEST_ASSERT_EQUAL_INT(-1, iwdg_timing(23000000u, IWDG_LSI_MAX_HZ, &t)); /* > 4096 x 256 / 47 kHz */
    TEST_ASSERT_EQUAL_INT(-1, iwdg_timing(1000u, 0u, &t));
}

static void test_start_programs_and_reloads(void)
{
    iwdg_timing_t t = {3u, 0x123u};
    TEST_ASSERT_EQUAL_INT(0, iwdg_start(WD, &t, 10u));
    TEST_ASSERT_EQUAL_HEX32(3u, regs.pr);
    TEST_ASSERT_EQUAL_HEX32(0x123u, regs.rlr);
    TEST_ASSERT_EQUAL_HEX32(IWDG_KEY_RELOAD, regs.kr); /* the last key written */
    regs.kr = 0u;
    iwdg_refresh(WD);
    TEST_ASSERT_EQUAL_HEX32(IWDG_KEY_RELOAD, regs.kr);
}

static void test_start_gives_up_on_a_busy_flag_that_stays(void)
{
    iwdg_timing_t t = {3u, 0x123u};
    regs.sr = IWDG_SR_PVU;
    TEST_ASSERT_EQUAL_INT(-1, iwdg_start(WD, &t, 100u));
    TEST_ASSERT_EQUAL_HEX32(0u, regs.pr);   /* not written while busy */
    TEST_ASSERT_EQUAL_HEX32(0u, regs.rlr);
    TEST_ASSERT_EQUAL_HEX32(IWDG_KEY_ACCESS, regs.kr); /* it got as far as unlocking */
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_timing_is_the_shortest_that_holds_the_bound_at_the_fastest_lsi);
    RUN_TEST(test_timing_of_100_ms);
    RUN_TEST(test_timing_refuses_zero_and_too_long);
    RUN_TEST(test_start_programs_and_reloads);
    RUN_TEST(test_start_gives_up_on_a_busy_flag_that_stays);
    return UNITY_END();
}
