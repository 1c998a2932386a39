/* Commands beyond the COMMAND signal's range (+/- 32.767 V) through the whole encode path:
 * the protocol glue alone (+/- 40 V, +/- 1e9 V, +/- inf, NaN), and the core from the feed-forward
 * table through law, drive limits and the frame, decoded here without the codec. A command
 * never leaves with the wrong sign; a supply above the range does not boot. Runs on the host,
 * under ASan + UBSan (float-cast-overflow included: the generated cast would trip it) and on
 * the Cortex-M4 under QEMU. */
#include "unity.h"
#include "fixture.h"

static fx_set_t set;
static fa_ctrl_t ctrl;
static fx_port_t io;
static fx_plant_t plant;

void setUp(void) {}
void tearDown(void) {}

/* Raw code of a COMMAND frame's armature_voltage, read from the bytes (little-endian int16). */
static int16_t code_of(const fa_frame_t *f)
{
    return (int16_t)(f->data[0] | (f->data[1] << 8));
}

static void test_command_range_constant_is_the_dbc_range(void)
{
    TEST_ASSERT_TRUE(flexarm_command_armature_voltage_is_in_phys_range(FA_COMMAND_VOLTS_MAX));
    TEST_ASSERT_TRUE(flexarm_command_armature_voltage_is_in_phys_range(-FA_COMMAND_VOLTS_MAX));
    TEST_ASSERT_FALSE(flexarm_command_armature_voltage_is_in_phys_range(nextafterf(FA_COMMAND_VOLTS_MAX, 1e9f)));
    TEST_ASSERT_FALSE(flexarm_command_armature_voltage_is_in_phys_range(nextafterf(-FA_COMMAND_VOLTS_MAX, -1e9f)));
    TEST_ASSERT_EQUAL_FLOAT(FA_COMMAND_VOLTS_MAX, flexarm_command_armature_voltage_decode(INT16_MAX));
}

static void test_out_of_range_requests_saturate_with_their_sign(void)
{
    static const float over[] = {32.7674f, 32.768f, 40.0f, 48.0f, 65.536f, 1e9f, 3.4e38f, INFINITY};
    for (unsigned i = 0; i < sizeof over / sizeof over[0]; ++i) {
        fa_frame_t f;
        fa_proto_command(&f, over[i], 1u, 2u, 3u);
        TEST_ASSERT_EQUAL_INT16(INT16_MAX, code_of(&f));
        fa_proto_command(&f, -over[i], 1u, 2u, 3u);
        TEST_ASSERT_EQUAL_INT16(-INT16_MAX, code_of(&f)); /* never -32768, the invalid mark */
    }
    TEST_ASSERT_EQUAL_INT16(0, fa_proto_volts_code(NAN));
    TEST_ASSERT_EQUAL_INT16(0, fa_proto_volts_code(-NAN));
    TEST_ASSERT_EQUAL_INT16(32767, fa_proto_volts_code(32.767f));
    TEST_ASSERT_EQUAL_INT16(-32767, fa_proto_volts_code(-32.767f));
    TEST_ASSERT_EQUAL_INT16(32766, fa_proto_volts_code(32.766f));
    TEST_ASSERT_EQUAL_INT16(-12345, fa_proto_volts_code(-12.345f));
}

static void test_status_codes_stay_in_their_ranges(void)
{
    fa_status_t s = {(fa_state_t)9, (fa_mode_t)0, (fa_fault_t)200, 1u, 0u, 0u, 0u, 0u, 0u, 0xFFFFFFFFu};
    struct flexarm_status_t m;
    fa_frame_t f;
    fa_proto_status(&f, &s);
    (void)flexarm_status_unpack(&m, f.data, f.dlc);
    TEST_ASSERT_EQUAL_UINT8(FA_STATE_FAULT, m.state);
    TEST_ASSERT_EQUAL_UINT8(FA_MODE_FEEDFORWARD, m.mode);
    TEST_ASSERT_EQUAL_UINT8(10u, m.fault);
    TEST_ASSERT_TRUE(flexarm_status_state_is_in_range(m.state) && flexarm_status_fault_is_in_range(m.fault));
    TEST_ASSERT_EQUAL_UINT8(15u, m.send_failures); /* modulo 16, never beyond its 4 bits */
    TEST_ASSERT_TRUE(flexarm_status_send_failures_is_in_range(m.send_failures));
}

/* Boot on tables whose feed-forward asks for `u` volts everywhere, supply supply_V; FF mode. */
static void boot_with_feedforward(float u, float supply_V)
{
    fx_params_t p;
    fa_port_t port;
    fa_frame_t f;
    fx_default_params(&p);
    p.t_end = 0.1;
    p.supply_V = supply_V;
    fx_build(&set, &p);
    for (uint32_t k = 0; k < set.rows; ++k) set.uff[k] = u;
    fx_recrc(&set, 0);
    port = fx_port_make(&io);
    fa_init(&ctrl, &port, set.list, FA_TABLE_COUNT, 0);
    fx_plant_init(&plant, &set);
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    fx_request(&ctrl, &io, FA_REQ_SET_MODE, FA_MODE_FEEDFORWARD);
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    fx_request(&ctrl, &io, FA_REQ_START, 0);
}

/* Steps with sensors at rest (the plant is not driven: the checks are on the frames). Returns
 * the steps run until a fault (or n). Every command has the request's sign or is 0, is within
 * +/- the supply, and moves by at most the slew step. */
static uint32_t drive(uint32_t n, float u)
{
    double prev = 0.0, slew = set.p.slew_V_per_s * set.p.T + 1e-3; /* + 1 count */
    uint32_t k;
    for (k = 0; k < n; ++k) {
        fa_frame_t f;
        double v;
        fx_plant_sensors(&plant, &f);
        (void)fa_on_frame(&ctrl, &f);
        fa_step(&ctrl, io.now_us);
        v = fx_command_volts(&io);
        TEST_ASSERT_TRUE(v == 0.0 || (v > 0.0) == (u > 0.0f));
        TEST_ASSERT_TRUE(fabs(v) <= set.p.supply_V + 0.5e-3);
        if (ctrl.sup.state == FA_STATE_FAULT) {
            TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)v);
            break;
        }
        TEST_ASSERT_TRUE(fabs(v - prev) <= slew);
        prev = v;
    }
    return k;
}

static void test_feedforward_beyond_the_supply_is_clamped_never_wrapped(void)
{
    static const float asks[] = {40.0f, -40.0f};
    for (unsigned i = 0; i < 2u; ++i) {
        /* supply at the top of the COMMAND range: 40 V goes out as 32.767 V, its sign kept */
        boot_with_feedforward(asks[i], FA_COMMAND_VOLTS_MAX);
        TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
        TEST_ASSERT_EQUAL_UINT32(50u, drive(50u, asks[i]));
        TEST_ASSERT_EQUAL_INT16(asks[i] > 0 ? INT16_MAX : -INT16_MAX, code_of(&io.last_command));
        /* 24 V supply: 40 V is within twice the supply, clamped to 24 V and no fault */
        boot_with_feedforward(asks[i], 24.0f);
        TEST_ASSERT_EQUAL_UINT32(50u, drive(50u, asks[i]));
        TEST_ASSERT_FLOAT_WITHIN(0.5e-3f, asks[i] > 0 ? 24.0f : -24.0f, (float)fx_command_volts(&io));
    }
}

static void test_absurd_feedforward_is_clamped_then_faults_at_zero_volts(void)
{
    static const float asks[] = {1e9f, -1e9f};
    for (unsigned i = 0; i < 2u; ++i) {
        uint32_t steps;
        boot_with_feedforward(asks[i], 24.0f);
        /* beyond FA_COMMAND_BOUND_FACTOR x supply for FA_COMMAND_BOUND_STEPS steps: divergence */
        steps = drive(100u, asks[i]);
        TEST_ASSERT_EQUAL_UINT32(FA_COMMAND_BOUND_STEPS - 1u, steps);
        TEST_ASSERT_EQUAL(FA_FAULT_DIVERGENCE, ctrl.sup.fault);
        TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
    }
}

static void test_supply_above_the_command_range_does_not_boot(void)
{
    boot_with_feedforward(40.0f, 48.0f); /* a 48 V supply: above the COMMAND's 32.767 V */
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, ctrl.sup.fault);
    TEST_ASSERT_EQUAL_INT(FA_TR_SUPPLY, ctrl.tables.reason);
    TEST_ASSERT_EQUAL_UINT32(0u, drive(20u, 40.0f)); /* faulted at once: 0 V */
    TEST_ASSERT_EQUAL_INT16(0, code_of(&io.last_command));
}

/* FF: a request between two codes (the default arm's static balance, -R r1 F / K_tau with
 * K_tau 8 % low: -0.0434783 V) goes out as codes on both sides of it, each within one code of
 * it, whose running sum stays within half a code of the requests' sum: the rounding error is
 * carried, not integrated by the free carriage into a drift. Nearest-code rounding would send
 * -0.043 V every step, 0.478 mV off each time. */
static void test_feedforward_rounding_error_is_carried_to_the_next_step(void)
{
    const float u = -0.0434783f;
    const double lsb = 1e-3;
    double sum = 0.0;
    int low = 0, high = 0;
    boot_with_feedforward(u, 24.0f);
    for (uint32_t k = 1; k <= 90u; ++k) {
        fa_frame_t f;
        double v;
        fx_plant_sensors(&plant, &f);
        (void)fa_on_frame(&ctrl, &f);
        fa_step(&ctrl, io.now_us);
        v = fx_command_volts(&io);
        TEST_ASSERT_TRUE(fabs(v - u) <= lsb * (1.0 + 1e-6));
        sum += v;
        TEST_ASSERT_TRUE(fabs(sum - (double)k * u) <= 0.5 * lsb * (1.0 + 1e-5));
        low += fabs(v + 0.043) < 1e-9;
        high += fabs(v + 0.044) < 1e-9;
    }
    TEST_ASSERT_EQUAL_INT(90, low + high);
    TEST_ASSERT_TRUE(low > 40 && high > 35); /* about 47 : 43 for a request 0.478 of the way */
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_command_range_constant_is_the_dbc_range);
    RUN_TEST(test_out_of_range_requests_saturate_with_their_sign);
    RUN_TEST(test_status_codes_stay_in_their_ranges);
    RUN_TEST(test_feedforward_beyond_the_supply_is_clamped_never_wrapped);
    RUN_TEST(test_absurd_feedforward_is_clamped_then_faults_at_zero_volts);
    RUN_TEST(test_supply_above_the_command_range_does_not_boot);
    RUN_TEST(test_feedforward_rounding_error_is_carried_to_the_next_step);
    return UNITY_END();
}
