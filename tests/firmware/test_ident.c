/* IDENT mode (ident.h, fa_tables.h): the excitation is the table as stored, played its number of
 * periods, then the friction ramp, then 0 V; the command is that plus the hold on the encoder
 * relative to the start position (checked against the fixture's own formula, frame by frame);
 * the run ends in done with the hold alone; every supervisor fault still applies (sensor
 * timeout, travel bound, command bound, non-finite, stop); the boot check refuses IDENT tables
 * and MODEL fields it cannot run. */
#include <float.h>

#include "unity.h"
#include "fixture.h"

static fx_set_t pristine, set;
static fa_ctrl_t ctrl;
static fx_port_t io;
static fx_plant_t plant;
static fa_table_set_t out;

void setUp(void)
{
    memcpy(&set, &pristine, sizeof set);
    fx_relink(&set);
}

void tearDown(void) {}

/* The fixture's schedule: K = periods * rows steps of excitation, Q steps a quarter ramp. */
static uint32_t excite_steps(void)
{
    return (uint32_t)set.p.ident_periods * set.p.ident_rows;
}

static uint32_t pause(void)
{
    return (uint32_t)floor(set.p.pause_s / set.p.T + 0.5);
}

static uint32_t quarter(void)
{
    return (uint32_t)floor(set.p.ramp_peak / (set.p.ramp_rate * set.p.T) + 0.5);
}

/* e[k] as fa_tables.h defines it, from the fixture's parameters (doubles). */
static double expected_excitation(uint32_t k)
{
    uint32_t K = excite_steps(), q = quarter();
    double d = set.p.ramp_peak / q;
    int64_t j = (int64_t)k - (int64_t)K - (int64_t)pause();
    if (k < K) return set.ident[k % set.p.ident_rows];
    if (j < 0) return 0.0; /* the pause */
    if (j < (int64_t)q) return d * (double)j;
    if (j < 3 * (int64_t)q) return d * (double)(2 * (int64_t)q - j);
    if (j < 4 * (int64_t)q) return d * (double)(j - 4 * (int64_t)q);
    return 0.0;
}

static void boot(void)
{
    fa_port_t port = fx_port_make(&io);
    fa_init(&ctrl, &port, set.list, FA_TABLE_COUNT, 0);
    fx_plant_init(&plant, &set);
}

/* Boot, carriage at x0, one sensor frame, IDENT mode, arm, start. */
static void start_ident(double x0)
{
    fa_frame_t f;
    boot();
    plant.x[0] = x0;
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    TEST_ASSERT_EQUAL_INT(1, fa_set_mode(&ctrl, FA_MODE_IDENT));
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    fx_request(&ctrl, &io, FA_REQ_START, 0);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    TEST_ASSERT_EQUAL(FA_MODE_IDENT, ctrl.sup.mode);
}

static void assert_fault(fa_fault_t cause)
{
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    TEST_ASSERT_EQUAL(cause, ctrl.sup.fault);
    fa_step(&ctrl, io.now_us);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
}

/* ---- the schedule alone ---- */

static void test_excitation_is_the_table_then_the_ramp_then_zero(void)
{
    fa_ident_t id;
    uint32_t K = excite_steps() + pause(), q = quarter();
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_tables_check(set.list, FA_TABLE_COUNT, NULL, &out));
    fa_ident_init(&id, &set.t[5], &set.model, (float)set.p.T);
    TEST_ASSERT_EQUAL_UINT32(K + 4u * q, fa_ident_end_step(&id));
    for (uint32_t k = 0; k < K + 4u * q + 10u; ++k) {
        /* the table as stored: every period the same bits. The ramp d j: d = peak / Q and the
         * product each round once, peak was rounded to float: within 1.5 FLT_EPSILON peak */
        float e = fa_ident_excitation(&id, k);
        if (k < excite_steps()) TEST_ASSERT_EQUAL_MEMORY(&set.ident[k % set.p.ident_rows], &e, sizeof e);
        else TEST_ASSERT_FLOAT_WITHIN(2.0f * FLT_EPSILON * (float)set.p.ramp_peak, (float)expected_excitation(k), e);
    }
    /* the pause is 0 V; the ramp's corners: +peak at K + Q, 0 at K + 2Q, -peak at K + 3Q, 0 at
     * the end (K here counts the pause too) */
    for (uint32_t k = excite_steps(); k < K; ++k) TEST_ASSERT_EQUAL_FLOAT(0.0f, fa_ident_excitation(&id, k));
    TEST_ASSERT_TRUE(pause() > 0u);
    TEST_ASSERT_FLOAT_WITHIN(1e-6f, (float)set.p.ramp_peak, fa_ident_excitation(&id, K + q));
    TEST_ASSERT_EQUAL_FLOAT(0.0f, fa_ident_excitation(&id, K + 2u * q));
    TEST_ASSERT_FLOAT_WITHIN(1e-6f, -(float)set.p.ramp_peak, fa_ident_excitation(&id, K + 3u * q));
    TEST_ASSERT_EQUAL_FLOAT(0.0f, fa_ident_excitation(&id, K + 4u * q));
}

static void test_q15_excitation_reads_as_stored(void)
{
    static int16_t raw[FX_MAX_ROWS];
    fa_ident_t id;
    float scale = 1.5f;
    for (uint32_t k = 0; k < set.p.ident_rows; ++k) raw[k] = (int16_t)floor(set.ident[k] / scale * 32768.0 + 0.5);
    set.t[5].format = FA_FORMAT_Q15;
    set.t[5].scale = scale;
    set.t[5].data = raw;
    fx_recrc(&set, 5);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_tables_check(set.list, FA_TABLE_COUNT, NULL, &out));
    fa_ident_init(&id, &set.t[5], &set.model, (float)set.p.T);
    for (uint32_t k = 0; k < set.p.ident_rows; k += 7u) {
        TEST_ASSERT_EQUAL_FLOAT(scale * (float)raw[k] * (1.0f / 32768.0f), fa_ident_excitation(&id, k + set.p.ident_rows));
    }
}

static void test_no_ramp_when_its_peak_is_zero(void)
{
    fa_ident_t id;
    set.model.ident_ramp_peak_V = 0.0f;
    fa_ident_init(&id, &set.t[5], &set.model, (float)set.p.T);
    TEST_ASSERT_EQUAL_UINT32(excite_steps() + pause(), fa_ident_end_step(&id));
    TEST_ASSERT_EQUAL_FLOAT(0.0f, fa_ident_excitation(&id, excite_steps()));
}

/* ---- the run in the controller ---- */

/* Every COMMAND of the run is e[k] - kp (x_b - x_start) - kd x_b'^ from the frame's own
 * encoder reading (1 mV resolution), the carriage stays near its start, the run ends in done
 * at K + 4Q steps and then holds with the hold alone. */
static void test_run_commands_the_excitation_plus_the_hold(void)
{
    const double x0 = 0.0123, lsb = 0.001;
    uint32_t end = excite_steps() + pause() + 4u * quarter();
    double travel = 0.0, hold_max = 0.0;
    start_ident(x0);
    TEST_ASSERT_FLOAT_WITHIN((float)set.m_per_count, (float)x0, ctrl.x_start);
    for (uint32_t k = 0; k < end + 50u; ++k) {
        fa_frame_t f;
        double x_b, want, hold;
        fx_plant_sensors(&plant, &f);
        (void)fa_on_frame(&ctrl, &f);
        x_b = (double)ctrl.z[0];
        hold = set.p.ident_kp * (x_b - (double)ctrl.x_start);
        fa_step(&ctrl, io.now_us);
        want = (k < end ? expected_excitation(k) : 0.0) - hold - set.p.ident_kd * (double)ctrl.obs.x[ctrl.n];
        TEST_ASSERT_FLOAT_WITHIN((float)(0.5 * lsb + 1e-6), (float)want, (float)fx_command_volts(&io));
        TEST_ASSERT_EQUAL(k < end ? FA_STATE_RUNNING : FA_STATE_DONE, ctrl.sup.state);
        fx_plant_step(&plant, fx_command_volts(&io));
        travel = fmax(travel, fabs(x_b - x0));
        hold_max = fmax(hold_max, fabs(hold));
    }
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, ctrl.sup.fault);
    TEST_ASSERT_TRUE(hold_max > 10.0 * lsb);   /* the hold did work ... */
    TEST_ASSERT_TRUE(travel < set.p.travel_max); /* ... and kept the carriage within its bound */
    TEST_ASSERT_EQUAL_UINT32(end, ctrl.run_step);
}

static void test_velocity_term_uses_the_estimate(void)
{
    set.model.ident_kd = 2.0f;
    fx_recrc(&set, 4);
    set.p.ident_kd = 2.0;
    start_ident(0.0);
    for (uint32_t k = 0; k < 300u; ++k) {
        fa_frame_t f;
        double want;
        fx_plant_sensors(&plant, &f);
        (void)fa_on_frame(&ctrl, &f);
        want = expected_excitation(k) - set.p.ident_kp * ((double)ctrl.z[0] - (double)ctrl.x_start);
        fa_step(&ctrl, io.now_us);
        /* the observer ran in this step before the law: x^_b' is the one the law used */
        want -= 2.0 * (double)ctrl.obs.x[ctrl.n];
        TEST_ASSERT_FLOAT_WITHIN(5e-4f + 1e-6f, (float)want, (float)fx_command_volts(&io));
        fx_plant_step(&plant, fx_command_volts(&io));
    }
}

static void test_sensor_timeout_faults_the_run(void)
{
    start_ident(0.0);
    for (uint32_t k = 0; k < 100u; ++k) fx_loop_step(&ctrl, &io, &plant);
    for (uint32_t k = 0; k < FA_SENSOR_TIMEOUT_STEPS; ++k) fa_step(&ctrl, io.now_us);
    assert_fault(FA_FAULT_SENSOR_TIMEOUT);
}

/* The carriage beyond ident_travel_max from its start is a divergence fault (0 V at once);
 * just inside, it is not. */
static void test_travel_beyond_its_bound_faults(void)
{
    const double bound = set.p.travel_max;
    fa_frame_t f;
    /* the observer's state bounds are their own check: opened here, so that the jump of the
     * carriage below meets the travel bound alone */
    for (uint32_t i = 1; i < 2u * set.n; ++i) set.model.state_max[i] = 1e6f;
    fx_recrc(&set, 4);
    start_ident(0.0);
    for (uint32_t k = 0; k < 10u; ++k) fx_loop_step(&ctrl, &io, &plant);
    plant.x[0] = bound - 2.0 * set.m_per_count;
    fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    plant.x[0] = bound + 2.0 * set.m_per_count;
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    fa_step(&ctrl, io.now_us);
    assert_fault(FA_FAULT_DIVERGENCE);
}

static void test_command_beyond_its_bound_for_long_faults(void)
{
    uint32_t k;
    set.model.ident_kp = 1e6f; /* any travel asks for thousands of volts */
    fx_recrc(&set, 4);
    start_ident(0.0);
    plant.x[0] = 0.01;
    for (k = 0; k < FA_COMMAND_BOUND_STEPS; ++k) {
        fx_loop_step(&ctrl, &io, &plant);
        plant.x[0] = 0.01; /* held there: the request stays beyond the bound */
        if (ctrl.sup.state == FA_STATE_FAULT) break;
        TEST_ASSERT_TRUE(fabs(fx_command_volts(&io)) <= set.p.supply_V + 1e-3); /* clamped */
    }
    TEST_ASSERT_EQUAL_UINT32(FA_COMMAND_BOUND_STEPS - 1u, k);
    assert_fault(FA_FAULT_DIVERGENCE);
}

static void test_nonfinite_command_faults(void)
{
    start_ident(0.0);
    fx_loop_step(&ctrl, &io, &plant);
    set.model.ident_kd = INFINITY; /* the hold itself overflows (tables are trusted after boot) */
    ctrl.obs.x[ctrl.n] = 0.0f;
    fx_loop_step(&ctrl, &io, &plant);
    assert_fault(FA_FAULT_NONFINITE);
}

static void test_stop_ends_the_run_at_zero_volts(void)
{
    start_ident(0.0);
    for (uint32_t k = 0; k < 200u; ++k) fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_TRUE(fabs(fx_command_volts(&io)) > 0.0);
    fx_request(&ctrl, &io, FA_REQ_STOP, 0);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    fa_step(&ctrl, io.now_us);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
}

/* The mode comes in a CONTROL frame too, and STATUS reports it. */
static void test_mode_by_frame_and_in_status(void)
{
    fa_frame_t f;
    struct flexarm_status_t st;
    boot();
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    fx_request(&ctrl, &io, FA_REQ_SET_MODE, FA_MODE_IDENT);
    TEST_ASSERT_EQUAL(FA_MODE_IDENT, ctrl.sup.mode);
    fa_step(&ctrl, io.now_us);
    TEST_ASSERT_EQUAL_INT(0, flexarm_status_unpack(&st, io.last_status.data, io.last_status.dlc));
    TEST_ASSERT_EQUAL_UINT8(FLEXARM_STATUS_MODE_IDENT_CHOICE, st.mode);
}

/* ---- boot check ---- */

#define REFUSED(why)                                                                        \
    do {                                                                                    \
        TEST_ASSERT_EQUAL_INT(FA_FAULT_TABLE_SCHEMA, fa_tables_check(set.list, FA_TABLE_COUNT, NULL, &out)); \
        TEST_ASSERT_EQUAL_STRING(fa_table_reason_name(why), fa_table_reason_name(out.reason)); \
    } while (0)

static void test_model_fields_the_run_cannot_use_are_refused(void)
{
    fa_model_t good = set.model;
    float *nonneg[] = {&set.model.ident_kp, &set.model.ident_kd, &set.model.ident_ramp_peak_V};
    float *pos[] = {&set.model.ident_ramp_rate_V_per_s, &set.model.ident_travel_max, &set.model.ident_periods};
    set.model.ident_pause_s = -1e-3f; fx_recrc(&set, 4); REFUSED(FA_TR_MODEL); set.model = good;
    for (unsigned i = 0; i < sizeof nonneg / sizeof nonneg[0]; ++i) {
        *nonneg[i] = -1e-3f; fx_recrc(&set, 4); REFUSED(FA_TR_MODEL); set.model = good;
        *nonneg[i] = 0.0f; fx_recrc(&set, 4);
        TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_tables_check(set.list, FA_TABLE_COUNT, NULL, &out));
        set.model = good;
    }
    for (unsigned i = 0; i < sizeof pos / sizeof pos[0]; ++i) {
        *pos[i] = 0.0f; fx_recrc(&set, 4); REFUSED(FA_TR_MODEL); set.model = good;
    }
    set.model.ident_periods = 2.5f; fx_recrc(&set, 4); REFUSED(FA_TR_MODEL); set.model = good;
    set.model.ident_ramp_peak_V = set.model.supply_V * 1.01f; fx_recrc(&set, 4); REFUSED(FA_TR_MODEL);
    set.model = good;
    fx_recrc(&set, 4);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_tables_check(set.list, FA_TABLE_COUNT, NULL, &out));
}

static void test_schedules_beyond_the_step_bound_are_refused(void)
{
    /* K = periods * rows beyond 2^24 steps */
    set.model.ident_periods = (float)(FA_RUN_STEPS_MAX / set.p.ident_rows + 1u);
    fx_recrc(&set, 4);
    REFUSED(FA_TR_IDENT);
    /* ... and exactly within it */
    set.model.ident_periods = (float)(FA_RUN_STEPS_MAX / set.p.ident_rows);
    set.model.ident_ramp_peak_V = 0.0f;
    fx_recrc(&set, 4);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_tables_check(set.list, FA_TABLE_COUNT, NULL, &out));
    /* a ramp so slow that its quarter alone passes 2^22 steps */
    set.model = pristine.model;
    set.model.ident_ramp_rate_V_per_s = 1e-6f;
    fx_recrc(&set, 4);
    REFUSED(FA_TR_IDENT);
    /* a pause beyond 2^24 steps */
    set.model = pristine.model;
    set.model.ident_pause_s = 2e4f;
    fx_recrc(&set, 4);
    REFUSED(FA_TR_IDENT);
}

static void test_excitation_beyond_the_supply_is_refused(void)
{
    set.ident[17] = (float)set.p.supply_V * 1.001f;
    fx_recrc(&set, 5);
    REFUSED(FA_TR_IDENT);
    TEST_ASSERT_EQUAL_UINT32(FA_TABLE_IDENT, out.reason_id);
    set.ident[17] = -(float)set.p.supply_V;
    fx_recrc(&set, 5);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_tables_check(set.list, FA_TABLE_COUNT, NULL, &out));
}

static void test_ident_table_contract(void)
{
    TEST_ASSERT_EQUAL_UINT32(1u, fa_table_expected_cols(FA_TABLE_IDENT));
    TEST_ASSERT_EQUAL_STRING("V", fa_table_expected_units(FA_TABLE_IDENT));
    TEST_ASSERT_EQUAL_STRING("ident", fa_table_reason_name(FA_TR_IDENT));
    memcpy(set.t[5].units, "m\0\0", 3);
    fx_recrc(&set, 5);
    REFUSED(FA_TR_UNITS);
    setUp();
    set.t[5].cols = 2u;
    fx_recrc(&set, 5);
    REFUSED(FA_TR_SHAPE);
    setUp();
    set.t[5].period_s = 2e-3f;
    fx_recrc(&set, 5);
    REFUSED(FA_TR_PERIOD);
}

int main(void)
{
    fx_params_t p;
    fx_default_params(&p);
    p.t_end = 0.5;
    fx_build(&pristine, &p);
    UNITY_BEGIN();
    RUN_TEST(test_excitation_is_the_table_then_the_ramp_then_zero);
    RUN_TEST(test_q15_excitation_reads_as_stored);
    RUN_TEST(test_no_ramp_when_its_peak_is_zero);
    RUN_TEST(test_run_commands_the_excitation_plus_the_hold);
    RUN_TEST(test_velocity_term_uses_the_estimate);
    RUN_TEST(test_sensor_timeout_faults_the_run);
    RUN_TEST(test_travel_beyond_its_bound_faults);
    RUN_TEST(test_command_beyond_its_bound_for_long_faults);
    RUN_TEST(test_nonfinite_command_faults);
    RUN_TEST(test_stop_ends_the_run_at_zero_volts);
    RUN_TEST(test_mode_by_frame_and_in_status);
    RUN_TEST(test_model_fields_the_run_cannot_use_are_refused);
    RUN_TEST(test_schedules_beyond_the_step_bound_are_refused);
    RUN_TEST(test_excitation_beyond_the_supply_is_refused);
    RUN_TEST(test_ident_table_contract);
    return UNITY_END();
}
