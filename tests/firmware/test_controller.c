/* The step function and its supervisor paths: every fault (tables, sensor timeout, sensor
 * range, non-finite, divergence of state or command, deadline), latching and clearing, and
 * every untrusted-frame case (wrong DLC, unknown id, stale sequence, wrong state), which must
 * be counted and must not change the output. */
#include "unity.h"
#include "fixture.h"

static fx_set_t pristine, set;
static fa_ctrl_t ctrl;
static fx_port_t io;
static fx_plant_t plant;

void setUp(void)
{
    memcpy(&set, &pristine, sizeof set);
    fx_relink(&set);
}

void tearDown(void) {}

static void boot(int lockstep)
{
    fa_port_t port = fx_port_make(&io);
    fa_init(&ctrl, &port, set.list, FA_TABLE_COUNT, lockstep);
    fx_plant_init(&plant, &set);
}

/* Boot, one sensor frame, then mode, arm and start; a few loop steps. */
static void run_loop(uint32_t steps)
{
    fa_frame_t f;
    boot(0);
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    fx_request(&ctrl, &io, FA_REQ_SET_MODE, FA_MODE_LOOP);
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    fx_request(&ctrl, &io, FA_REQ_START, 0);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    for (uint32_t k = 0; k < steps; ++k) fx_loop_step(&ctrl, &io, &plant);
}

static void assert_fault(fa_fault_t cause)
{
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    TEST_ASSERT_EQUAL(cause, ctrl.sup.fault);
    fa_step(&ctrl, io.now_us);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
    TEST_ASSERT_EQUAL_FLOAT(0.0f, ctrl.volts);
}

/* ---- tables ---- */

static void test_crc_mismatch_boots_into_fault_and_refuses_to_arm(void)
{
    fa_frame_t f;
    set.yref[10] += 1e-3f; /* data changed after the CRC was taken */
    boot(0);
    assert_fault(FA_FAULT_TABLE_CRC);
    TEST_ASSERT_NULL(ctrl.model);
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    TEST_ASSERT_EQUAL_UINT32(1u, ctrl.rejected_state);
    /* clearing does not help while the table is still wrong ... */
    fx_request(&ctrl, &io, FA_REQ_CLEAR_FAULT, 0);
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    TEST_ASSERT_EQUAL_UINT32(2u, ctrl.rejected_state);
    /* ... and does once it is right again */
    set.yref[10] -= 1e-3f;
    fx_request(&ctrl, &io, FA_REQ_CLEAR_FAULT, 0);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    TEST_ASSERT_NOT_NULL(ctrl.model);
}

static void test_schema_mismatch_boots_into_fault(void)
{
    set.t[3].schema = FA_TABLE_SCHEMA + 1u;
    boot(0);
    assert_fault(FA_FAULT_TABLE_SCHEMA);
}

static void test_boot_status_and_heartbeat_report_the_tables(void)
{
    struct flexarm_heartbeat_t hb;
    struct flexarm_status_t st;
    boot(0);
    fa_step(&ctrl, io.now_us);
    TEST_ASSERT_EQUAL_UINT32(1u, io.heartbeats);
    (void)flexarm_heartbeat_unpack(&hb, io.last_heartbeat.data, io.last_heartbeat.dlc);
    (void)flexarm_status_unpack(&st, io.last_status.data, io.last_status.dlc);
    TEST_ASSERT_EQUAL_UINT8(FA_STATE_IDLE, hb.hb_state);
    TEST_ASSERT_EQUAL_UINT16(set.t[4].config_hash[0] | (set.t[4].config_hash[1] << 8), hb.hb_config_hash);
    TEST_ASSERT_FLOAT_WITHIN(1e-4f, (float)set.p.lambda, flexarm_heartbeat_hb_lambda_decode(hb.hb_lambda));
    TEST_ASSERT_FLOAT_WITHIN(1e-4f, (float)set.lambda0, flexarm_heartbeat_hb_lambda0_decode(hb.hb_lambda0));
    TEST_ASSERT_EQUAL_UINT8(FA_STATE_IDLE, st.state);
    TEST_ASSERT_EQUAL_UINT8(FA_MODE_BOTH, st.mode);
    TEST_ASSERT_EQUAL_UINT16(1u, st.status_step);
    for (int k = 0; k < 100; ++k) fa_step(&ctrl, io.now_us);
    TEST_ASSERT_EQUAL_UINT32(2u, io.heartbeats);
    TEST_ASSERT_EQUAL_UINT32(101u, io.commands);
    TEST_ASSERT_EQUAL_UINT32(101u, io.statuses);
}

/* ---- supervisor sequence ---- */

static void test_arm_needs_a_sensor_sample_and_output_is_zero_until_running(void)
{
    fa_frame_t f;
    boot(0);
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    TEST_ASSERT_EQUAL_UINT32(1u, ctrl.rejected_state);
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    TEST_ASSERT_EQUAL(FA_STATE_ARMED, ctrl.sup.state);
    fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
    fx_request(&ctrl, &io, FA_REQ_STOP, 0);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
}

static void test_done_holds_the_last_reference_and_stop_returns_to_idle(void)
{
    run_loop(set.rows + 5u);
    TEST_ASSERT_EQUAL(FA_STATE_DONE, ctrl.sup.state);
    TEST_ASSERT_EQUAL_FLOAT(set.yref[3u * (set.rows - 1u)], ctrl.ref.y);
    fx_request(&ctrl, &io, FA_REQ_STOP, 0);
    fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
}

static void test_requests_in_the_wrong_state_are_ignored_and_counted(void)
{
    boot(0);
    fx_request(&ctrl, &io, FA_REQ_START, 0);          /* not armed */
    fx_request(&ctrl, &io, FA_REQ_STOP, 0);           /* nothing to stop */
    fx_request(&ctrl, &io, FA_REQ_CLEAR_FAULT, 0);    /* no fault */
    fx_request(&ctrl, &io, FA_REQ_SET_MODE, 0);       /* no mode */
    fx_request(&ctrl, &io, FA_REQ_SET_MODE, 9);       /* unknown mode */
    fx_request(&ctrl, &io, FA_REQ_NONE, 0);
    fx_request(&ctrl, &io, 77, 0);                    /* unknown request */
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    TEST_ASSERT_EQUAL(FA_MODE_BOTH, ctrl.sup.mode);
    TEST_ASSERT_EQUAL_UINT32(7u, ctrl.rejected_state);
    run_loop(10u);
    fx_request(&ctrl, &io, FA_REQ_SET_MODE, FA_MODE_FEEDFORWARD); /* not while running */
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    TEST_ASSERT_EQUAL(FA_MODE_LOOP, ctrl.sup.mode);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    TEST_ASSERT_EQUAL_UINT32(2u, ctrl.rejected_state);
    TEST_ASSERT_TRUE(fa_set_mode(&ctrl, FA_MODE_BOTH) == 0);
}

/* ---- sensor faults ---- */

static void test_sensor_timeout_after_missed_steps(void)
{
    run_loop(20u);
    for (uint32_t k = 1; k < FA_SENSOR_TIMEOUT_STEPS; ++k) {
        fa_step(&ctrl, io.now_us); /* no sensor frame */
        TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    }
    fa_step(&ctrl, io.now_us);
    assert_fault(FA_FAULT_SENSOR_TIMEOUT);
    /* latched: fresh sensors do not clear it, a clear request does */
    fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    fx_request(&ctrl, &io, FA_REQ_CLEAR_FAULT, 0);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, ctrl.sup.fault);
}

static void test_missed_sensor_frames_below_the_limit_are_bridged(void)
{
    run_loop(20u);
    for (int round = 0; round < 50; ++round) {
        for (uint32_t k = 1; k < FA_SENSOR_TIMEOUT_STEPS; ++k) {
            fa_step(&ctrl, io.now_us);
            fx_plant_step(&plant, fx_command_volts(&io));
        }
        fx_loop_step(&ctrl, &io, &plant);
    }
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
}

static void send_sensor_codes(int32_t enc, int16_t strain, int16_t force, int16_t moment)
{
    struct flexarm_sensors_t m;
    fa_frame_t f;
    m.encoder_counts = enc;
    m.root_strain_raw = strain;
    m.tip_force = force;
    m.tip_moment = moment;
    m.sensor_seq = ++plant.seq;
    memset(&f, 0, sizeof f);
    f.id = FLEXARM_SENSORS_FRAME_ID;
    f.dlc = FLEXARM_SENSORS_LENGTH;
    (void)flexarm_sensors_pack(f.data, &m, sizeof f.data);
    (void)fa_on_frame(&ctrl, &f);
}

static void test_invalid_sensor_codes_fault(void)
{
    const int32_t bad[4][4] = {{-131072, 0, 0, 0}, {0, -8192, 0, 0}, {0, 0, -2048, 0}, {0, 0, 0, -2048}};
    for (int i = 0; i < 4; ++i) {
        run_loop(5u);
        send_sensor_codes(bad[i][0], (int16_t)bad[i][1], (int16_t)bad[i][2], (int16_t)bad[i][3]);
        assert_fault(FA_FAULT_SENSOR_RANGE);
        /* cleared only after a valid sample */
        fx_request(&ctrl, &io, FA_REQ_CLEAR_FAULT, 0);
        TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
        send_sensor_codes(0, 0, 0, 0);
        fx_request(&ctrl, &io, FA_REQ_CLEAR_FAULT, 0);
        TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    }
}

static void test_travel_beyond_the_state_bound_faults(void)
{
    run_loop(5u);
    /* 131071 counts of 3.8 um are 0.5 m: lower the bound below that */
    set.model.state_max[0] = 0.4f;
    send_sensor_codes(131071, 0, 0, 0);
    assert_fault(FA_FAULT_SENSOR_RANGE);
}

static void test_nonfinite_sensor_value_faults(void)
{
    run_loop(5u);
    set.model.encoder_m_per_count = 3e38f; /* counts * scale overflows to inf */
    send_sensor_codes(1000, 0, 0, 0);
    assert_fault(FA_FAULT_NONFINITE);
}

/* ---- divergence ---- */

static void test_tracking_error_beyond_bound_faults(void)
{
    run_loop(50u);
    for (uint32_t i = 0; i < 2u * ctrl.n; ++i) set.model.state_max[i] = 1e3f; /* only y_err_max */
    for (int k = 0; k < 3; ++k) {                 /* the carriage "jumps" by 5 cm */
        send_sensor_codes((int32_t)(0.05 / set.m_per_count), 0, 0, 0);
        fa_step(&ctrl, io.now_us);
    }
    assert_fault(FA_FAULT_DIVERGENCE);
}

static void test_state_beyond_bound_faults(void)
{
    run_loop(50u);
    ctrl.obs.x[ctrl.n + 1u] = 2.0f * set.model.state_max[ctrl.n + 1u];
    fx_loop_step(&ctrl, &io, &plant);
    assert_fault(FA_FAULT_DIVERGENCE);
}

static void test_nonfinite_state_faults(void)
{
    run_loop(50u);
    ctrl.obs.x[1] = NAN;
    fx_loop_step(&ctrl, &io, &plant);
    assert_fault(FA_FAULT_NONFINITE);
}

static void test_nonfinite_command_faults(void)
{
    run_loop(50u);
    set.model.Kd = INFINITY; /* the law itself overflows */
    fx_loop_step(&ctrl, &io, &plant);
    assert_fault(FA_FAULT_NONFINITE);
}

static void test_command_beyond_bound_for_long_faults(void)
{
    uint32_t k;
    run_loop(700u); /* mid-move */
    set.model.supply_V = 0.01f; /* every request is now far beyond 2 x supply */
    set.model.y_err_max = 1.0f;
    for (k = 1; k < FA_COMMAND_BOUND_STEPS; ++k) {
        fx_loop_step(&ctrl, &io, &plant);
        if (ctrl.sup.state == FA_STATE_FAULT) break;
        TEST_ASSERT_TRUE(fabs(fx_command_volts(&io)) <= 0.01 + 1e-3); /* saturated */
    }
    if (ctrl.sup.state != FA_STATE_FAULT) fx_loop_step(&ctrl, &io, &plant);
    assert_fault(FA_FAULT_DIVERGENCE);
}

static void test_output_is_clamped_and_slew_limited(void)
{
    float prev = 0.0f;
    int clamped = 0, slewed = 0;
    set.model.supply_V = 0.9f;       /* the move wants about 1.15 V */
    set.model.slew_V_per_s = 5.0f;   /* 5 mV per 1 ms step, the move wants about 7 V/s */
    set.model.y_err_max = 1.0f;
    fx_recrc(&set, 4);
    run_loop(0u);
    for (int k = 0; k < 1000; ++k) {
        fx_loop_step(&ctrl, &io, &plant);
        TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
        TEST_ASSERT_TRUE(fabsf(ctrl.volts) <= 0.9f);
        TEST_ASSERT_TRUE(fabsf(ctrl.volts - prev) <= 0.005f + 1e-6f);
        clamped += fabsf(ctrl.volts) == 0.9f;
        slewed += fabsf(ctrl.volts - prev) > 0.005f - 1e-6f;
        prev = ctrl.volts;
    }
    TEST_ASSERT_TRUE(clamped > 0);
    TEST_ASSERT_TRUE(slewed > 0);
}

/* ---- deadline ---- */

static void test_deadline_overrun_beyond_the_bound_faults(void)
{
    run_loop(10u);
    io.step_cost_us = 2u * ctrl.period_us; /* every step now ends two periods late */
    for (uint32_t k = 0; k < FA_DEADLINE_MISSES_MAX; ++k) {
        fx_loop_step(&ctrl, &io, &plant);
        TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    }
    fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL_UINT32(FA_DEADLINE_MISSES_MAX + 1u, ctrl.deadline_misses);
    io.step_cost_us = 0u;
    assert_fault(FA_FAULT_DEADLINE);
}

static void test_deadline_bound_can_be_changed_or_disabled(void)
{
    run_loop(10u);
    ctrl.deadline_misses_max = 0u; /* never fault */
    io.step_cost_us = 2u * ctrl.period_us;
    for (int k = 0; k < 20; ++k) fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    TEST_ASSERT_EQUAL_UINT32(20u, ctrl.deadline_misses);
    ctrl.deadline_misses_max = 30u;
    for (int k = 0; k < 10; ++k) fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state); /* 30 consecutive: still tolerated */
    fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    TEST_ASSERT_EQUAL(FA_FAULT_DEADLINE, ctrl.sup.fault);
}

static void test_isolated_deadline_misses_are_counted_only(void)
{
    run_loop(10u);
    for (int k = 0; k < 20; ++k) {
        io.step_cost_us = (k % 2) ? 2u * ctrl.period_us : 0u;
        fx_loop_step(&ctrl, &io, &plant);
    }
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    TEST_ASSERT_EQUAL_UINT32(10u, ctrl.deadline_misses);
}

/* ---- untrusted frames ---- */

static void test_bad_frames_are_counted_and_leave_the_output_alone(void)
{
    fa_frame_t f, good;
    uint8_t accepted;
    run_loop(100u);
    accepted = io.control_seq; /* the START request's */
    fx_plant_sensors(&plant, &good);
    /* wrong DLC of every received id */
    f = good; f.dlc = 7; (void)fa_on_frame(&ctrl, &f);
    fx_control_frame(&f, FA_REQ_STOP, 0, (uint8_t)(accepted + 1u)); f.dlc = 8; (void)fa_on_frame(&ctrl, &f);
    memset(&f, 0, sizeof f); f.id = FLEXARM_SYNC_FRAME_ID; f.dlc = 2; (void)fa_on_frame(&ctrl, &f);
    f = good; f.dlc = 15; (void)fa_on_frame(&ctrl, &f);
    TEST_ASSERT_EQUAL_UINT32(4u, ctrl.rejected_dlc);
    /* unknown, extended, remote, error frames, and the firmware's own ids */
    f = good; f.id = 0x7FF; (void)fa_on_frame(&ctrl, &f);
    f = good; f.id |= FA_FRAME_EXT; (void)fa_on_frame(&ctrl, &f);
    f = good; f.id |= FA_FRAME_RTR; (void)fa_on_frame(&ctrl, &f);
    f = good; f.id |= FA_FRAME_ERR; (void)fa_on_frame(&ctrl, &f);
    f = good; f.id = FLEXARM_COMMAND_FRAME_ID; (void)fa_on_frame(&ctrl, &f);
    f = good; f.id = FLEXARM_STATUS_FRAME_ID; (void)fa_on_frame(&ctrl, &f);
    TEST_ASSERT_EQUAL_UINT32(6u, ctrl.rejected_id);
    /* stale sequence counters: a repeat, an old one; a stale STOP request */
    (void)fa_on_frame(&ctrl, &good);
    (void)fa_on_frame(&ctrl, &good);
    fx_plant_sensors(&plant, &f); f.data[7] = (uint8_t)(plant.seq - 5u); (void)fa_on_frame(&ctrl, &f);
    fx_control_frame(&f, FA_REQ_STOP, 0, accepted); (void)fa_on_frame(&ctrl, &f);
    TEST_ASSERT_EQUAL_UINT32(3u, ctrl.rejected_stale);
    /* SYNC without lockstep is a wrong-state frame */
    memset(&f, 0, sizeof f); f.id = FLEXARM_SYNC_FRAME_ID; f.dlc = 4; TEST_ASSERT_EQUAL_INT(0, fa_on_frame(&ctrl, &f));
    TEST_ASSERT_EQUAL_UINT32(1u, ctrl.rejected_state);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    /* the counters reach the STATUS frame */
    fa_step(&ctrl, io.now_us);
    {
        struct flexarm_status_t st;
        (void)flexarm_status_unpack(&st, io.last_status.data, io.last_status.dlc);
        TEST_ASSERT_EQUAL_UINT8(4u, st.rejected_dlc);
        TEST_ASSERT_EQUAL_UINT8(6u, st.rejected_id);
        TEST_ASSERT_EQUAL_UINT8(3u, st.rejected_stale);
        TEST_ASSERT_EQUAL_UINT8(1u, st.rejected_state);
    }
}

/* The same run with and without a flood of random bad frames between the steps gives the same
 * commands bit for bit. */
static void test_random_bad_frames_do_not_change_the_commands(void)
{
    static float clean[400];
    uint32_t lcg = 12345u;
    run_loop(0u);
    for (int k = 0; k < 400; ++k) { fx_loop_step(&ctrl, &io, &plant); clean[k] = ctrl.volts; }
    run_loop(0u);
    for (int k = 0; k < 400; ++k) {
        for (int j = 0; j < 8; ++j) {
            fa_frame_t f;
            lcg = lcg * 1664525u + 1013904223u;
            f.id = (lcg >> 8) & 0x7FFu;
            if (f.id == FLEXARM_SENSORS_FRAME_ID || f.id == FLEXARM_CONTROL_FRAME_ID
                || f.id == FLEXARM_SYNC_FRAME_ID) {
                f.dlc = (uint8_t)((lcg >> 4) % 9u);           /* known id: wrong lengths only */
                if (f.dlc == 8u || f.dlc == 3u || f.dlc == 4u) f.dlc = 1u;
            } else {
                f.dlc = (uint8_t)((lcg >> 4) % 16u);          /* even invalid DLCs */
            }
            if (j == 7) f.id |= (lcg & 1u) ? FA_FRAME_EXT : FA_FRAME_RTR;
            for (int b = 0; b < 8; ++b) f.data[b] = (uint8_t)(lcg >> (b * 3));
            (void)fa_on_frame(&ctrl, &f);
        }
        fx_loop_step(&ctrl, &io, &plant);
        TEST_ASSERT_EQUAL_FLOAT(clean[k], ctrl.volts);
    }
    TEST_ASSERT_TRUE(ctrl.rejected_id + ctrl.rejected_dlc == 400u * 8u);
}

/* ---- lockstep ---- */

static void test_lockstep_steps_on_fresh_sync_only(void)
{
    struct flexarm_sync_t s;
    fa_frame_t f;
    boot(1);
    memset(&f, 0, sizeof f);
    f.id = FLEXARM_SYNC_FRAME_ID;
    f.dlc = FLEXARM_SYNC_LENGTH;
    s.sync_step = 5u;
    (void)flexarm_sync_pack(f.data, &s, sizeof f.data);
    fx_port_push(&io, &f);
    fx_port_push(&io, &f);                      /* repeated: stale */
    s.sync_step = 4u;
    (void)flexarm_sync_pack(f.data, &s, sizeof f.data);
    fx_port_push(&io, &f);                      /* older: stale */
    s.sync_step = 0x80000005u;                  /* half the range ahead: stale (wrap-safe) */
    (void)flexarm_sync_pack(f.data, &s, sizeof f.data);
    fx_port_push(&io, &f);
    s.sync_step = 6u;
    (void)flexarm_sync_pack(f.data, &s, sizeof f.data);
    fx_port_push(&io, &f);
    TEST_ASSERT_EQUAL_UINT32(2u, fa_poll(&ctrl, 64u));
    TEST_ASSERT_EQUAL_UINT32(3u, ctrl.rejected_stale);
    TEST_ASSERT_EQUAL_UINT32(0u, fa_poll(&ctrl, 64u));
}

static void test_poll_is_bounded(void)
{
    fa_frame_t f;
    boot(0);
    memset(&f, 0, sizeof f);
    f.id = 0x555;
    for (int k = 0; k < 20; ++k) fx_port_push(&io, &f);
    (void)fa_poll(&ctrl, 8u);
    TEST_ASSERT_EQUAL_UINT32(8u, ctrl.rejected_id);
    (void)fa_poll(&ctrl, 64u);
    TEST_ASSERT_EQUAL_UINT32(20u, ctrl.rejected_id);
}

/* A frame the port refuses to send (full transmit queue) is counted; the next STATUS that goes
 * out reports the count (modulo 16), and the control loop goes on unchanged. */
static void test_send_failures_are_counted_in_status(void)
{
    struct flexarm_status_t st;
    run_loop(10u);
    TEST_ASSERT_EQUAL_UINT32(0u, ctrl.send_failures);
    uint32_t statuses = io.statuses;
    io.refuse = 2u; /* this step's COMMAND and STATUS */
    fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL_UINT32(2u, io.refused);
    TEST_ASSERT_EQUAL_UINT32(2u, ctrl.send_failures);
    TEST_ASSERT_EQUAL_UINT32(statuses, io.statuses); /* that STATUS never reached the bus */
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    fx_loop_step(&ctrl, &io, &plant);
    (void)flexarm_status_unpack(&st, io.last_status.data, io.last_status.dlc);
    TEST_ASSERT_EQUAL_UINT8(2u, st.send_failures);
    TEST_ASSERT_EQUAL_UINT8(FA_FAULT_NONE, st.fault);
    /* 15 more refusals: the 4-bit field wraps, the controller's count does not */
    io.refuse = 15u;
    for (int k = 0; k < 8; ++k) fx_loop_step(&ctrl, &io, &plant);
    TEST_ASSERT_EQUAL_UINT32(17u, ctrl.send_failures);
    fx_loop_step(&ctrl, &io, &plant);
    (void)flexarm_status_unpack(&st, io.last_status.data, io.last_status.dlc);
    TEST_ASSERT_EQUAL_UINT8(1u, st.send_failures);
}

static void test_halt_sends_zero_volts_and_stops(void)
{
    run_loop(600u);
    TEST_ASSERT_TRUE(fabsf(ctrl.volts) > 0.0f);
    fa_halt(&ctrl);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
}

int main(void)
{
    fx_params_t p;
    fx_default_params(&p);
    p.t_end = 1.0;
    fx_build(&pristine, &p);
    UNITY_BEGIN();
    RUN_TEST(test_crc_mismatch_boots_into_fault_and_refuses_to_arm);
    RUN_TEST(test_schema_mismatch_boots_into_fault);
    RUN_TEST(test_boot_status_and_heartbeat_report_the_tables);
    RUN_TEST(test_arm_needs_a_sensor_sample_and_output_is_zero_until_running);
    RUN_TEST(test_done_holds_the_last_reference_and_stop_returns_to_idle);
    RUN_TEST(test_requests_in_the_wrong_state_are_ignored_and_counted);
    RUN_TEST(test_sensor_timeout_after_missed_steps);
    RUN_TEST(test_missed_sensor_frames_below_the_limit_are_bridged);
    RUN_TEST(test_invalid_sensor_codes_fault);
    RUN_TEST(test_travel_beyond_the_state_bound_faults);
    RUN_TEST(test_nonfinite_sensor_value_faults);
    RUN_TEST(test_tracking_error_beyond_bound_faults);
    RUN_TEST(test_state_beyond_bound_faults);
    RUN_TEST(test_nonfinite_state_faults);
    RUN_TEST(test_nonfinite_command_faults);
    RUN_TEST(test_command_beyond_bound_for_long_faults);
    RUN_TEST(test_output_is_clamped_and_slew_limited);
    RUN_TEST(test_deadline_overrun_beyond_the_bound_faults);
    RUN_TEST(test_deadline_bound_can_be_changed_or_disabled);
    RUN_TEST(test_isolated_deadline_misses_are_counted_only);
    RUN_TEST(test_bad_frames_are_counted_and_leave_the_output_alone);
    RUN_TEST(test_random_bad_frames_do_not_change_the_commands);
    RUN_TEST(test_lockstep_steps_on_fresh_sync_only);
    RUN_TEST(test_poll_is_bounded);
    RUN_TEST(test_send_failures_are_counted_in_status);
    RUN_TEST(test_halt_sends_zero_volts_and_stops);
    return UNITY_END();
}
