/* Protocol glue over the generated codec: classification of every frame (id, flags, DLC),
 * decoding of each received frame, the invalid sensor codes, sequence freshness with wrap,
 * and the encoding of COMMAND, STATUS and HEARTBEAT, checked against the codec's unpack. */
#include "unity.h"
#include "protocol.h"
#include "flexarm.h"

#include <math.h>
#include <string.h>

void setUp(void) {}
void tearDown(void) {}

/* The command's volts come back within half a count plus what the float codec resolves: the
 * decode raw * 0.001f rounds (half an ulp of v) and carries |raw| |0.001f - 1e-3| <= 24000 *
 * 4.8e-11 = 1.1e-6 (under one ulp of 24 V); volts_code's rest v - decode(raw) carries the same
 * again, which can tip a near-tie to the other count. Bound: lsb / 2 + 3 ulp(v). */
static float command_resolution(float volts)
{
    float lsb = flexarm_command_armature_voltage_decode(1) - flexarm_command_armature_voltage_decode(0);
    float a = fabsf(volts);
    return 0.5f * lsb + 3.0f * (nextafterf(a, INFINITY) - a);
}

static fa_frame_t frame(uint32_t id, uint8_t dlc)
{
    fa_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.dlc = dlc;
    return f;
}

static void test_classification(void)
{
    static const struct { uint32_t id; uint8_t dlc; fa_rx_kind_t kind; } cases[] = {
        {FLEXARM_SYNC_FRAME_ID, 4, FA_RX_SYNC},       {FLEXARM_SYNC_FRAME_ID, 8, FA_RX_BAD_DLC},
        {FLEXARM_SENSORS_FRAME_ID, 8, FA_RX_SENSORS}, {FLEXARM_SENSORS_FRAME_ID, 0, FA_RX_BAD_DLC},
        {FLEXARM_CONTROL_FRAME_ID, 3, FA_RX_CONTROL}, {FLEXARM_CONTROL_FRAME_ID, 2, FA_RX_BAD_DLC},
        {FLEXARM_COMMAND_FRAME_ID, 8, FA_RX_BAD_ID},  {FLEXARM_STATUS_FRAME_ID, 8, FA_RX_BAD_ID},
        {FLEXARM_HEARTBEAT_FRAME_ID, 8, FA_RX_BAD_ID}, {0x000, 0, FA_RX_BAD_ID},
        {FLEXARM_SENSORS_FRAME_ID | FA_FRAME_EXT, 8, FA_RX_BAD_ID},
        {FLEXARM_SENSORS_FRAME_ID | FA_FRAME_RTR, 8, FA_RX_BAD_ID},
        {FLEXARM_SENSORS_FRAME_ID | FA_FRAME_ERR, 8, FA_RX_BAD_ID},
    };
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
        fa_frame_t f = frame(cases[i].id, cases[i].dlc);
        fa_rx_t rx;
        fa_proto_decode(&f, &rx);
        TEST_ASSERT_EQUAL_INT(cases[i].kind, rx.kind);
    }
}

static void test_sensor_decoding_and_invalid_codes(void)
{
    struct flexarm_sensors_t m = {-131071, 8191, -2047, 2047, 200};
    fa_frame_t f = frame(FLEXARM_SENSORS_FRAME_ID, 8);
    fa_rx_t rx;
    (void)flexarm_sensors_pack(f.data, &m, 8);
    fa_proto_decode(&f, &rx);
    TEST_ASSERT_EQUAL_INT32(-131071, rx.sensors.encoder_counts);
    TEST_ASSERT_EQUAL_INT32(8191, rx.sensors.strain_raw);
    TEST_ASSERT_FLOAT_WITHIN(1e-6f, -2.047f, rx.sensors.tip_force);
    TEST_ASSERT_FLOAT_WITHIN(1e-7f, 0.2047f, rx.sensors.tip_moment);
    TEST_ASSERT_EQUAL_UINT8(200, rx.sensors.seq);
    TEST_ASSERT_EQUAL_UINT8(1, rx.sensors.codes_valid);
    m.tip_moment = -2048; /* the invalid mark */
    (void)flexarm_sensors_pack(f.data, &m, 8);
    fa_proto_decode(&f, &rx);
    TEST_ASSERT_EQUAL_UINT8(0, rx.sensors.codes_valid);
}

static void test_sync_and_control_decoding(void)
{
    struct flexarm_sync_t s = {0xDEADBEEFu};
    struct flexarm_control_t c = {FLEXARM_CONTROL_REQUEST_SET_MODE_CHOICE, 2, 77};
    fa_frame_t f = frame(FLEXARM_SYNC_FRAME_ID, 4);
    fa_rx_t rx;
    (void)flexarm_sync_pack(f.data, &s, 8);
    fa_proto_decode(&f, &rx);
    TEST_ASSERT_EQUAL_HEX32(0xDEADBEEFu, rx.sync_step);
    f = frame(FLEXARM_CONTROL_FRAME_ID, 3);
    (void)flexarm_control_pack(f.data, &c, 8);
    fa_proto_decode(&f, &rx);
    TEST_ASSERT_EQUAL_UINT8(FA_REQ_SET_MODE, rx.request);
    TEST_ASSERT_EQUAL_UINT8(FA_MODE_LOOP, rx.mode);
    TEST_ASSERT_EQUAL_UINT8(77, rx.control_seq);
}

static void test_sequence_freshness_wraps(void)
{
    TEST_ASSERT_TRUE(fa_seq_is_fresh(10, 11));
    TEST_ASSERT_TRUE(fa_seq_is_fresh(10, 137));
    TEST_ASSERT_FALSE(fa_seq_is_fresh(10, 138));
    TEST_ASSERT_FALSE(fa_seq_is_fresh(10, 10));
    TEST_ASSERT_FALSE(fa_seq_is_fresh(10, 9));
    TEST_ASSERT_TRUE(fa_seq_is_fresh(255, 0));
    TEST_ASSERT_TRUE(fa_seq_is_fresh(250, 3));
    TEST_ASSERT_FALSE(fa_seq_is_fresh(3, 250));
}

static void test_command_encoding(void)
{
    static const float volts[] = {0.0f, 1.2345f, -23.999f, 24.0f, -0.0004f, 0.0006f, -1.2347f, 0.0109f};
    for (unsigned i = 0; i < sizeof volts / sizeof volts[0]; ++i) {
        fa_frame_t f;
        struct flexarm_command_t m;
        fa_proto_command(&f, volts[i], (uint8_t)(250u + i), 9, 0xFFFFFFF0u + i);
        TEST_ASSERT_EQUAL_HEX32(FLEXARM_COMMAND_FRAME_ID, f.id);
        TEST_ASSERT_EQUAL_UINT8(FLEXARM_COMMAND_LENGTH, f.dlc);
        (void)flexarm_command_unpack(&m, f.data, f.dlc);
        TEST_ASSERT_FLOAT_WITHIN(command_resolution(volts[i]), volts[i],
                                 flexarm_command_armature_voltage_decode(m.armature_voltage));
        TEST_ASSERT_EQUAL_UINT8(250u + i, m.command_seq);
        TEST_ASSERT_EQUAL_UINT8(9, m.sensor_seq_used);
        TEST_ASSERT_EQUAL_HEX32(0xFFFFFFF0u + i, m.command_step);
    }
}

static void test_status_encoding_wraps_counters(void)
{
    fa_status_t s = {FA_STATE_RUNNING, FA_MODE_LOOP, FA_FAULT_NONE, 70000u, 300u, 64u, 65u, 127u, 3u, 17u};
    struct flexarm_status_t m;
    fa_frame_t f;
    fa_proto_status(&f, &s);
    (void)flexarm_status_unpack(&m, f.data, f.dlc);
    TEST_ASSERT_EQUAL_UINT8(FA_STATE_RUNNING, m.state);
    TEST_ASSERT_EQUAL_UINT8(FA_MODE_LOOP, m.mode);
    TEST_ASSERT_EQUAL_UINT8(FA_FAULT_NONE, m.fault);
    TEST_ASSERT_EQUAL_UINT16(70000u - 65536u, m.status_step);
    TEST_ASSERT_EQUAL_UINT8(255u, m.deadline_misses); /* saturates */
    TEST_ASSERT_EQUAL_UINT8(0u, m.rejected_dlc);      /* modulo 64 */
    TEST_ASSERT_EQUAL_UINT8(1u, m.rejected_id);
    TEST_ASSERT_EQUAL_UINT8(63u, m.rejected_stale);
    TEST_ASSERT_EQUAL_UINT8(3u, m.rejected_state);
    TEST_ASSERT_EQUAL_UINT8(1u, m.send_failures);     /* modulo 16 */
}

static void test_heartbeat_encoding(void)
{
    const uint8_t hash[2] = {0x34, 0x12};
    struct flexarm_heartbeat_t m;
    fa_frame_t f;
    fa_proto_heartbeat(&f, FA_STATE_FAULT, 7, 0.3f, 0.4247f, hash);
    (void)flexarm_heartbeat_unpack(&m, f.data, f.dlc);
    TEST_ASSERT_EQUAL_UINT8(FA_STATE_FAULT, m.hb_state);
    TEST_ASSERT_EQUAL_UINT8(7, m.hb_counter);
    TEST_ASSERT_EQUAL_UINT16(3000, m.hb_lambda);
    TEST_ASSERT_EQUAL_UINT16(4247, m.hb_lambda0);
    TEST_ASSERT_EQUAL_HEX16(0x1234, m.hb_config_hash);
    fa_proto_heartbeat(&f, FA_STATE_IDLE, 0, -1.0f, 100.0f, hash); /* out of range: saturate */
    (void)flexarm_heartbeat_unpack(&m, f.data, f.dlc);
    TEST_ASSERT_EQUAL_UINT16(0, m.hb_lambda);
    TEST_ASSERT_EQUAL_UINT16(65535, m.hb_lambda0);
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_classification);
    RUN_TEST(test_sensor_decoding_and_invalid_codes);
    RUN_TEST(test_sync_and_control_decoding);
    RUN_TEST(test_sequence_freshness_wraps);
    RUN_TEST(test_command_encoding);
    RUN_TEST(test_status_encoding_wraps_counters);
    RUN_TEST(test_heartbeat_encoding);
    return UNITY_END();
}
