/* The Cortex-M4 port's bxCAN driver against RM0090's register layout, run on a RAM image of
 * the register block (host and QEMU; neither has a bxCAN): bit timing, BTR and mailbox
 * encodings, filter programming, TX mailbox choice, the FIFO0 interrupt into the ring.
 * The driver source is compiled into this file so the core's generic test rules build it. */
#include "unity.h"

#include "../../firmware/port/cortex-m4/bxcan.c"

#include <string.h>

static bxcan_regs_t regs;
#define CAN ((volatile bxcan_regs_t *)&regs)

void setUp(void) { memset(&regs, 0, sizeof regs); }
void tearDown(void) {}

static void test_timing_is_exact_with_sample_point_near_87_5(void)
{
    static const uint32_t clocks[] = {16000000u, 42000000u, 45000000u, 48000000u, 50000000u};
    static const uint32_t rates[] = {125000u, 250000u, 500000u, 1000000u};
    unsigned found = 0;
    for (unsigned i = 0; i < sizeof clocks / sizeof clocks[0]; ++i) {
        for (unsigned j = 0; j < sizeof rates / sizeof rates[0]; ++j) {
            bxcan_timing_t t = {0u, 0u, 0u, 0u};
            if (bxcan_timing(clocks[i], rates[j], &t) != 0) continue;
            ++found;
            uint32_t tq = 1u + t.bs1 + t.bs2;
            TEST_ASSERT_EQUAL_UINT32(clocks[i], rates[j] * tq * t.prescaler);
            TEST_ASSERT_TRUE(tq >= 8u && tq <= 25u);
            TEST_ASSERT_TRUE(t.bs1 >= 1u && t.bs1 <= 16u && t.bs2 >= 1u && t.bs2 <= 8u);
            TEST_ASSERT_TRUE(t.sjw >= 1u && t.sjw <= t.bs2 && t.sjw <= 4u);
            uint32_t sp = 1000u * (1u + t.bs1) / tq;
            TEST_ASSERT_TRUE(sp >= 800u && sp <= 900u);
        }
    }
    TEST_ASSERT_TRUE(found >= 15u); /* these clocks give most of the usual rates */
}

static void test_timing_of_the_image_clock(void)
{
    /* APB1 = 42 MHz, 1 Mbit/s: 42 = 3 x 14 quanta, 1 + 11 + 2, sample point 12/14 */
    bxcan_timing_t t = {0u, 0u, 0u, 0u};
    TEST_ASSERT_EQUAL_INT(0, bxcan_timing(42000000u, 1000000u, &t));
    TEST_ASSERT_EQUAL_UINT32(3u, t.prescaler);
    TEST_ASSERT_EQUAL_UINT32(11u, t.bs1);
    TEST_ASSERT_EQUAL_UINT32(2u, t.bs2);
    /* BTR: SJW-1 at 24, TS2-1 at 20, TS1-1 at 16, BRP-1 at 0 */
    TEST_ASSERT_EQUAL_HEX32((1u << 24) | (1u << 20) | (10u << 16) | 2u, bxcan_btr(&t));
}

static void test_timing_refuses_inexact_rates(void)
{
    bxcan_timing_t t = {0u, 0u, 0u, 0u};
    TEST_ASSERT_EQUAL_INT(-1, bxcan_timing(42000000u, 333333u, &t));
    TEST_ASSERT_EQUAL_INT(-1, bxcan_timing(42000000u, 0u, &t));
    TEST_ASSERT_EQUAL_INT(-1, bxcan_timing(7000000u, 1000000u, &t)); /* 7 quanta: below 8 */
}

static void test_mailbox_layout_of_standard_and_extended_frames(void)
{
    fa_frame_t f = {0x110u, 8u, {1, 2, 3, 4, 5, 6, 7, 8}};
    bxcan_mailbox_t m;
    bxcan_pack(&f, &m);
    TEST_ASSERT_EQUAL_HEX32(0x110u << 21, m.ir);
    TEST_ASSERT_EQUAL_HEX32(8u, m.dtr);
    TEST_ASSERT_EQUAL_HEX32(0x04030201u, m.dlr);
    TEST_ASSERT_EQUAL_HEX32(0x08070605u, m.dhr);

    fa_frame_t e = {0x1ABCDE12u | FA_FRAME_EXT | FA_FRAME_RTR, 0u, {0}};
    bxcan_pack(&e, &m);
    TEST_ASSERT_EQUAL_HEX32((0x1ABCDE12u << 3) | BXCAN_IR_IDE | BXCAN_IR_RTR, m.ir);
    fa_frame_t back = {0u, 0u, {0}};
    bxcan_unpack(&m, &back);
    TEST_ASSERT_EQUAL_HEX32(e.id, back.id);
    TEST_ASSERT_EQUAL_UINT8(0u, back.dlc);
}

static void test_pack_unpack_round_trip(void)
{
    uint32_t x = 12345u;
    for (unsigned k = 0; k < 500u; ++k) {
        fa_frame_t f, g;
        x = x * 1664525u + 1013904223u;
        f.id = (x & 1u) ? ((x >> 3) & 0x1FFFFFFFu) | FA_FRAME_EXT : (x >> 5) & 0x7FFu;
        f.dlc = (uint8_t)(k % 9u);
        for (unsigned b = 0; b < 8u; ++b) f.data[b] = (uint8_t)(x >> (b * 4u));
        bxcan_mailbox_t m;
        bxcan_pack(&f, &m);
        bxcan_unpack(&m, &g);
        TEST_ASSERT_EQUAL_HEX32(f.id, g.id);
        TEST_ASSERT_EQUAL_UINT8(f.dlc, g.dlc);
        TEST_ASSERT_EQUAL_MEMORY(f.data, g.data, 8);
    }
}

static void test_send_uses_the_first_empty_mailbox_and_writes_txrq_last(void)
{
    fa_frame_t f = {0x120u, 3u, {0xAA, 0xBB, 0xCC, 0, 0, 0, 0, 0}};
    regs.tsr = (BXCAN_TSR_TME0 << 1) | (BXCAN_TSR_TME0 << 2); /* mailbox 0 busy */
    TEST_ASSERT_EQUAL_INT(0, bxcan_send(CAN, &f));
    TEST_ASSERT_EQUAL_HEX32(0u, regs.tx[0].ir);
    TEST_ASSERT_EQUAL_HEX32((0x120u << 21) | BXCAN_IR_TXRQ, regs.tx[1].ir);
    TEST_ASSERT_EQUAL_HEX32(3u, regs.tx[1].dtr);
    TEST_ASSERT_EQUAL_HEX32(0x00CCBBAAu, regs.tx[1].dlr);
    regs.tsr = 0u;
    TEST_ASSERT_EQUAL_INT(-1, bxcan_send(CAN, &f));
    regs.tsr = BXCAN_TSR_TME0;
    f.id = FA_FRAME_ERR | 1u;
    TEST_ASSERT_EQUAL_INT(-2, bxcan_send(CAN, &f));
    f.id = 0x120u;
    f.dlc = 9u;
    TEST_ASSERT_EQUAL_INT(-2, bxcan_send(CAN, &f));
}

static void test_fifo0_interrupt_fills_the_ring(void)
{
    static bxcan_ring_t ring;
    fa_frame_t f = {0u, 0u, {0}};
    memset(&ring, 0, sizeof ring);
    regs.rx[0].ir = 0x130u << 21;
    regs.rx[0].dtr = 3u | (5u << 8); /* DLC 3, filter match index 5 */
    regs.rx[0].dlr = 0x00030201u;
    regs.rf0r = 1u;
    bxcan_rx_isr(CAN, &ring);
    TEST_ASSERT_EQUAL_HEX32(BXCAN_RF0R_RFOM, regs.rf0r); /* the mailbox was released */
    TEST_ASSERT_EQUAL_INT(1, bxcan_recv(CAN, &ring, &f));
    TEST_ASSERT_EQUAL_HEX32(0x130u, f.id);
    TEST_ASSERT_EQUAL_UINT8(3u, f.dlc);
    TEST_ASSERT_EQUAL_UINT8(2u, f.data[1]);
    TEST_ASSERT_EQUAL_INT(0, bxcan_recv(CAN, &ring, &f));
    regs.esr = BXCAN_ESR_BOFF;
    TEST_ASSERT_EQUAL_INT(-1, bxcan_recv(CAN, &ring, &f));
}

static void test_full_ring_counts_drops_and_overruns(void)
{
    static bxcan_ring_t ring;
    memset(&ring, 0, sizeof ring);
    regs.rx[0].ir = 0x110u << 21;
    for (unsigned k = 0; k < BXCAN_RING + 2u; ++k) {
        regs.rf0r = 1u;
        bxcan_rx_isr(CAN, &ring);
    }
    TEST_ASSERT_EQUAL_UINT32(BXCAN_RING, ring.head - ring.tail);
    TEST_ASSERT_EQUAL_UINT32(2u, ring.dropped);
    regs.rf0r = BXCAN_RF0R_FOVR;
    bxcan_rx_isr(CAN, &ring);
    TEST_ASSERT_EQUAL_UINT32(3u, ring.dropped);
}

static void test_init_programs_timing_and_list_filters(void)
{
    static const uint16_t ids[] = {0x080u, 0x110u, 0x130u};
    bxcan_timing_t t = {3u, 11u, 2u, 2u};
    /* RAM never acknowledges: no INAK -> -2 */
    TEST_ASSERT_EQUAL_INT(-2, bxcan_init(CAN, &t, ids, 3u, 100u));
    /* INAK stuck at 1: initialisation is entered and programmed, leaving it times out -> -3 */
    regs.msr = BXCAN_MSR_INAK;
    TEST_ASSERT_EQUAL_INT(-3, bxcan_init(CAN, &t, ids, 3u, 100u));
    TEST_ASSERT_EQUAL_HEX32(bxcan_btr(&t), regs.btr);
    TEST_ASSERT_EQUAL_HEX32((0x080u << 5) | ((0x110u << 5) << 16), regs.fb[0].fr1);
    TEST_ASSERT_EQUAL_HEX32((0x130u << 5) | ((0x130u << 5) << 16), regs.fb[0].fr2);
    TEST_ASSERT_EQUAL_HEX32(1u, regs.fm1r);  /* bank 0 in list mode */
    TEST_ASSERT_EQUAL_HEX32(0u, regs.fs1r);  /* 16-bit scale */
    TEST_ASSERT_EQUAL_HEX32(0u, regs.ffa1r); /* FIFO0 */
    TEST_ASSERT_EQUAL_HEX32(1u, regs.fa1r);  /* active */
    TEST_ASSERT_EQUAL_HEX32(0u, regs.fmr & BXCAN_FMR_FINIT);
    TEST_ASSERT_EQUAL_HEX32(BXCAN_IER_FMPIE0, regs.ier);
    TEST_ASSERT_EQUAL_HEX32(BXCAN_MCR_ABOM | BXCAN_MCR_RFLM, regs.mcr); /* INRQ released */
    TEST_ASSERT_EQUAL_INT(-4, bxcan_init(CAN, &t, ids, 0u, 100u));
    t.bs2 = 9u;
    TEST_ASSERT_EQUAL_INT(-1, bxcan_init(CAN, &t, ids, 3u, 100u));
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_timing_is_exact_with_sample_point_near_87_5);
    RUN_TEST(test_timing_of_the_image_clock);
    RUN_TEST(test_timing_refuses_inexact_rates);
    RUN_TEST(test_mailbox_layout_of_standard_and_extended_frames);
    RUN_TEST(test_pack_unpack_round_trip);
    RUN_TEST(test_send_uses_the_first_empty_mailbox_and_writes_txrq_last);
    RUN_TEST(test_fifo0_interrupt_fills_the_ring);
    RUN_TEST(test_full_ring_counts_drops_and_overruns);
    RUN_TEST(test_init_programs_timing_and_list_filters);
    return UNITY_END();
}
