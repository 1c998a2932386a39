/* The serial-arm controller: the set-points it streams in every state (the table in a run, the
 * first row when armed, the last one held after a stop or a fault, nothing before the first arm),
 * its faults, and its reaction to every kind of frame (sarm.h). */
#include <math.h>

#include "unity.h"
#include "sarm_fixture.h"

static sx_set_t s;
static sx_port_t p;
static fa_port_t port;
static fa_sarm_t c;
static sx_servo_t servo;

static void boot(uint32_t n, uint32_t rows, float t0, int lockstep)
{
    sx_build(&s, n, rows, t0);
    port = sx_port_make(&p);
    fa_sarm_init(&c, &port, s.list, FA_JOINT_TABLE_COUNT, lockstep);
    sx_servo_init(&servo, n, 0.005, 0.01);
}

void setUp(void) { boot(3u, 16u, 0.0f, 0); }
void tearDown(void) {}

static void run_to_running(void)
{
    sx_loop_step(&c, &p, &servo); /* encoders in */
    sx_request(&c, &p, FA_REQ_ARM);
    TEST_ASSERT_EQUAL(FA_STATE_ARMED, c.sup.state);
    sx_loop_step(&c, &p, &servo);
    sx_request(&c, &p, FA_REQ_START);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, c.sup.state);
}

static void test_boot_binds_the_set_and_sends_nothing_before_arm(void)
{
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
    TEST_ASSERT_EQUAL_UINT32(3u, c.n);
    TEST_ASSERT_EQUAL_UINT32(10000u, c.period_us);
    TEST_ASSERT_EQUAL_UINT32(16u, c.end_step);
    for (int k = 0; k < 5; ++k) sx_loop_step(&c, &p, &servo);
    TEST_ASSERT_EQUAL_UINT32(0u, p.setpoints);
    TEST_ASSERT_EQUAL_UINT32(5u, p.statuses);
    TEST_ASSERT_EQUAL_INT(FA_STATE_IDLE, sx_state(&p));
}

static void test_a_run_streams_every_row_then_holds_the_last(void)
{
    run_to_running();
    for (uint32_t r = 0; r < s.rows + 5u; ++r) {
        sx_loop_step(&c, &p, &servo);
        TEST_ASSERT_EQUAL_UINT32(3u, p.sp_this_step);
        for (uint32_t j = 0; j < 3u; ++j) {
            uint32_t row = r < s.rows ? r : s.rows - 1u;
            TEST_ASSERT_EQUAL_FLOAT(s.sp[row * 3u + j], p.sp[j]); /* the stored float, exactly */
            TEST_ASSERT_EQUAL_INT(0, p.hold[j]);
            TEST_ASSERT_EQUAL_INT(0, p.nominal[j]);
        }
    }
    TEST_ASSERT_EQUAL(FA_STATE_DONE, c.sup.state);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, c.sup.fault);
    TEST_ASSERT_FLOAT_WITHIN(1e-6f, s.sp[(s.rows - 1u) * 3u + 2u], (float)servo.q[2]);
}

static void test_before_t0_the_first_row_holds(void)
{
    boot(2u, 8u, 0.05f, 0); /* the schedule starts 5 steps after START */
    run_to_running();
    for (uint32_t k = 0; k <= 5u; ++k) { /* run steps 0..5: t <= t0, the first row */
        sx_loop_step(&c, &p, &servo);
        TEST_ASSERT_EQUAL_FLOAT(s.sp[1], p.sp[1]);
    }
    sx_loop_step(&c, &p, &servo); /* run step 6: the second row, as stored */
    TEST_ASSERT_EQUAL_FLOAT(s.sp[1 * 2u + 1u], p.sp[1]);
    TEST_ASSERT_EQUAL_UINT32(13u, c.end_step); /* t0 / T + rows - 1 = 12 is the last row's step */
}

static void test_arm_needs_every_encoder_at_the_start_pose(void)
{
    fa_frame_t f;
    sx_request(&c, &p, FA_REQ_ARM); /* no encoder yet */
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
    TEST_ASSERT_EQUAL_UINT32(1u, c.rejected_state);
    sx_joint_state(&f, 0u, 0.0f, 1u);
    (void)fa_sarm_on_frame(&c, &f);
    sx_joint_state(&f, 1u, 0.0f, 1u);
    (void)fa_sarm_on_frame(&c, &f);
    sx_request(&c, &p, FA_REQ_ARM); /* joint 2 missing */
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
    sx_joint_state(&f, 2u, 0.011f, 1u); /* beyond the 0.01 rad bound of row 0 */
    (void)fa_sarm_on_frame(&c, &f);
    sx_request(&c, &p, FA_REQ_ARM);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
    sx_joint_state(&f, 2u, 0.009f, 2u);
    (void)fa_sarm_on_frame(&c, &f);
    sx_request(&c, &p, FA_REQ_ARM);
    TEST_ASSERT_EQUAL(FA_STATE_ARMED, c.sup.state);
    fa_sarm_step(&c, p.now_us); /* armed: the first row goes out */
    TEST_ASSERT_EQUAL_UINT32(3u, p.setpoints);
    TEST_ASSERT_EQUAL_FLOAT(s.sp[2], p.sp[2]);
}

static void test_stop_holds_the_last_set_point_every_step(void)
{
    float held[3];
    run_to_running();
    for (int k = 0; k < 7; ++k) sx_loop_step(&c, &p, &servo);
    memcpy(held, p.sp, sizeof held);
    sx_request(&c, &p, FA_REQ_STOP);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
    for (int k = 0; k < 10; ++k) {
        sx_loop_step(&c, &p, &servo);
        TEST_ASSERT_EQUAL_UINT32(3u, p.sp_this_step);
        for (uint32_t j = 0; j < 3u; ++j) {
            TEST_ASSERT_EQUAL_FLOAT(held[j], p.sp[j]);
            TEST_ASSERT_EQUAL_INT(1, p.hold[j]);
        }
    }
    /* the hold pose is 7 rows into the ramp, 4.2e-3 rad from row 0 on joint 2: within the
       bound, so a re-arm is allowed and goes back to row 0 (a step within the bound) */
    sx_request(&c, &p, FA_REQ_ARM);
    TEST_ASSERT_EQUAL(FA_STATE_ARMED, c.sup.state);
}

static void test_divergence_faults_and_holds_without_a_jump(void)
{
    float held[3];
    for (uint32_t j = 0; j < 3u; ++j) s.lim[j] = 1.5e-3f; /* joint 2 ramps to 3e-3 rad */
    sx_recrc(&s);
    fa_sarm_init(&c, &port, s.list, FA_JOINT_TABLE_COUNT, 0);
    run_to_running();
    servo.a = 0.0; /* the drives stop following */
    while (c.sup.state == FA_STATE_RUNNING) {
        memcpy(held, p.sp, sizeof held);
        sx_loop_step(&c, &p, &servo);
        TEST_ASSERT_TRUE(c.run_step < 16u);
    }
    TEST_ASSERT_EQUAL(FA_FAULT_DIVERGENCE, c.sup.fault);
    TEST_ASSERT_EQUAL_INT(FA_STATE_FAULT, sx_state(&p));
    TEST_ASSERT_EQUAL_INT(FA_FAULT_DIVERGENCE, sx_fault(&p));
    for (int k = 0; k < 5; ++k) {
        for (uint32_t j = 0; j < 3u; ++j) {
            TEST_ASSERT_EQUAL_FLOAT(held[j], p.sp[j]); /* the set-point of the step before */
            TEST_ASSERT_EQUAL_INT(1, p.hold[j]);
        }
        sx_loop_step(&c, &p, &servo);
    }
    sx_request(&c, &p, FA_REQ_CLEAR_FAULT);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
    sx_loop_step(&c, &p, &servo);
    TEST_ASSERT_EQUAL_FLOAT(held[2], p.sp[2]);
    TEST_ASSERT_EQUAL_INT(1, p.hold[2]);
    /* the encoders sit at row 0, but the held set-point is beyond the bound from it: arming
       would send that jump */
    sx_request(&c, &p, FA_REQ_ARM);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
}

static void test_missing_encoders_time_out(void)
{
    run_to_running();
    sx_loop_step(&c, &p, &servo);
    for (uint32_t k = 0; k < FA_SENSOR_TIMEOUT_STEPS; ++k) {
        TEST_ASSERT_EQUAL(FA_STATE_RUNNING, c.sup.state);
        fa_sarm_step(&c, p.now_us); /* no JOINT_STATE */
    }
    TEST_ASSERT_EQUAL(FA_FAULT_SENSOR_TIMEOUT, c.sup.fault);
    TEST_ASSERT_EQUAL_INT(1, p.hold[0]);
}

static void test_encoder_values_fault(void)
{
    fa_frame_t f;
    sx_joint_state(&f, 1u, NAN, ++p.js_seq[1]);
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL(FA_FAULT_NONFINITE, c.sup.fault);
    sx_request(&c, &p, FA_REQ_CLEAR_FAULT); /* joint 1 has no valid sample yet */
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, c.sup.state);
    sx_loop_step(&c, &p, &servo);
    sx_request(&c, &p, FA_REQ_CLEAR_FAULT);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
    sx_joint_state(&f, 0u, 1000.5f, 10u); /* beyond the DBC range */
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL(FA_FAULT_SENSOR_RANGE, c.sup.fault);
    sx_joint_state(&f, 0u, INFINITY, 11u);
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL(FA_FAULT_SENSOR_RANGE, c.sup.fault); /* the first cause stays */
}

static void test_every_other_frame_is_counted_or_ignored(void)
{
    fa_frame_t f;
    sx_joint_state(&f, 3u, 0.0f, 1u); /* joint index beyond the table's 3 joints */
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL_UINT32(1u, c.rejected_id);
    sx_joint_state(&f, 0u, 0.0f, 5u);
    (void)fa_sarm_on_frame(&c, &f);
    sx_joint_state(&f, 0u, 0.0f, 5u); /* repeated sequence number */
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL_UINT32(1u, c.rejected_stale);
    f.dlc = 5u;
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL_UINT32(1u, c.rejected_dlc);
    memset(&f, 0, sizeof f);
    f.id = FLEXARM_WRENCH_FRAME_ID;
    f.dlc = FLEXARM_WRENCH_LENGTH;
    (void)fa_sarm_on_frame(&c, &f); /* for the host: nothing counted */
    TEST_ASSERT_EQUAL_UINT32(1u, c.rejected_dlc);
    TEST_ASSERT_EQUAL_UINT32(1u, c.rejected_id);
    f.dlc = 8u;
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL_UINT32(2u, c.rejected_dlc);
    f.id = FLEXARM_SENSORS_FRAME_ID; /* the rack arm's sensors */
    f.dlc = FLEXARM_SENSORS_LENGTH;
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL_UINT32(2u, c.rejected_id);
    f.id = FLEXARM_JOINT_STATE_FRAME_ID | FA_FRAME_EXT;
    f.dlc = FLEXARM_JOINT_STATE_LENGTH;
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL_UINT32(3u, c.rejected_id);
    f.id = FLEXARM_CONTROL_FRAME_ID;
    f.dlc = 2u;
    (void)fa_sarm_on_frame(&c, &f);
    TEST_ASSERT_EQUAL_UINT32(3u, c.rejected_dlc);
    sx_request(&c, &p, FA_REQ_SET_MODE); /* no law modes in this build */
    TEST_ASSERT_EQUAL_UINT32(1u, c.rejected_state);
    p.control_seq--; /* a stale CONTROL */
    sx_request(&c, &p, FA_REQ_ARM);
    TEST_ASSERT_EQUAL_UINT32(2u, c.rejected_stale);
    memset(&f, 0, sizeof f);
    f.id = FLEXARM_SYNC_FRAME_ID;
    f.dlc = FLEXARM_SYNC_LENGTH;
    TEST_ASSERT_EQUAL_INT(0, fa_sarm_on_frame(&c, &f)); /* no lockstep */
    TEST_ASSERT_EQUAL_UINT32(2u, c.rejected_state);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
}

static fa_frame_t sync_frame(uint32_t step)
{
    fa_frame_t f;
    struct flexarm_sync_t m;
    memset(&f, 0, sizeof f);
    f.id = FLEXARM_SYNC_FRAME_ID;
    f.dlc = FLEXARM_SYNC_LENGTH;
    m.sync_step = step;
    (void)flexarm_sync_pack(f.data, &m, sizeof f.data);
    return f;
}

static void test_lockstep_sync_and_poll(void)
{
    fa_frame_t f;
    boot(2u, 8u, 0.0f, 1);
    f = sync_frame(1u);
    TEST_ASSERT_EQUAL_INT(1, fa_sarm_on_frame(&c, &f));
    TEST_ASSERT_EQUAL_INT(0, fa_sarm_on_frame(&c, &f)); /* repeated */
    TEST_ASSERT_EQUAL_UINT32(1u, c.rejected_stale);
    run_to_running();
    f = sync_frame(1u + FA_SYNC_MAX_AHEAD + 1u); /* too far ahead while active */
    TEST_ASSERT_EQUAL_INT(0, fa_sarm_on_frame(&c, &f));
    TEST_ASSERT_EQUAL_UINT32(2u, c.rejected_stale);
    f = sync_frame(2u);
    sx_push(&p, &f);
    sx_joint_state(&f, 0u, 0.0f, ++p.js_seq[0]);
    sx_push(&p, &f);
    f = sync_frame(3u);
    sx_push(&p, &f);
    TEST_ASSERT_EQUAL_UINT32(2u, fa_sarm_poll(&c, 8u));
    TEST_ASSERT_EQUAL_UINT32(0u, fa_sarm_poll(&c, 8u));
}

static void test_watchdog_faults_a_run_once(void)
{
    run_to_running();
    sx_loop_step(&c, &p, &servo);
    TEST_ASSERT_EQUAL_INT(0, fa_sarm_watchdog(&c, c.last_step_us + c.watchdog_us));
    p.sp_this_step = 0u;
    TEST_ASSERT_EQUAL_INT(1, fa_sarm_watchdog(&c, c.last_step_us + c.watchdog_us + 1u));
    TEST_ASSERT_EQUAL(FA_FAULT_WATCHDOG, c.sup.fault);
    TEST_ASSERT_EQUAL_UINT32(3u, p.sp_this_step); /* the hold, at once */
    TEST_ASSERT_EQUAL_INT(1, p.hold[0]);
    TEST_ASSERT_EQUAL_INT(FA_STATE_FAULT, sx_state(&p));
    TEST_ASSERT_EQUAL_INT(0, fa_sarm_watchdog(&c, c.last_step_us + 10u * c.watchdog_us));
    TEST_ASSERT_EQUAL_UINT32(1u, c.watchdog_trips);
}

static void test_late_steps_fault_after_the_tolerated_misses(void)
{
    run_to_running();
    p.step_cost_us = 20000u; /* every step ends two periods after its release */
    for (uint32_t k = 0; k <= FA_DEADLINE_MISSES_MAX; ++k) {
        TEST_ASSERT_EQUAL(FA_STATE_RUNNING, c.sup.state);
        sx_loop_step(&c, &p, &servo);
    }
    TEST_ASSERT_EQUAL(FA_FAULT_DEADLINE, c.sup.fault);
    p.step_cost_us = 0u;
    sx_loop_step(&c, &p, &servo);
    TEST_ASSERT_EQUAL_UINT32(0u, c.deadline_consecutive);
}

static void test_the_nominal_table_on_request_in_idle(void)
{
    TEST_ASSERT_EQUAL_INT(1, fa_sarm_set_nominal(&c, 1));
    run_to_running();
    TEST_ASSERT_EQUAL_INT(0, fa_sarm_set_nominal(&c, 0));
    for (int k = 0; k < 6; ++k) sx_loop_step(&c, &p, &servo);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, p.sp[2]);
    TEST_ASSERT_EQUAL_INT(1, p.nominal[2]);
}

static void test_heartbeat_send_failures_and_halt(void)
{
    run_to_running();
    TEST_ASSERT_EQUAL_UINT32(1u, p.heartbeats);
    TEST_ASSERT_EQUAL_HEX8(0x5a, p.last_heartbeat.data[6]);
    TEST_ASSERT_EQUAL_HEX8(0x11, p.last_heartbeat.data[7]);
    p.refuse = 2u;
    sx_loop_step(&c, &p, &servo);
    TEST_ASSERT_EQUAL_UINT32(2u, c.send_failures);
    fa_sarm_halt(&c);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
    TEST_ASSERT_EQUAL_INT(1, p.hold[1]);
}

static void test_a_refused_set_faults_and_a_fixed_one_clears(void)
{
    float keep = s.sp[3];
    s.sp[3] += 1.0f; /* CRC */
    fa_sarm_init(&c, &port, s.list, FA_JOINT_TABLE_COUNT, 0);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_CRC, c.sup.fault);
    TEST_ASSERT_EQUAL_UINT32(0u, c.n);
    fa_sarm_step(&c, 0u);
    TEST_ASSERT_EQUAL_UINT32(0u, p.setpoints);
    TEST_ASSERT_EQUAL_INT(0, fa_sarm_watchdog(&c, 1000000u));
    sx_request(&c, &p, FA_REQ_CLEAR_FAULT);
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, c.sup.state);
    s.sp[3] = keep;
    sx_request(&c, &p, FA_REQ_CLEAR_FAULT);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, c.sup.state);
    TEST_ASSERT_EQUAL_UINT32(3u, c.n);
}

static void test_set_point_frames_saturate_to_the_dbc_range(void)
{
    fa_frame_t f;
    struct flexarm_joint_setpoint_t m;
    const float in[5] = {2000.0f, -INFINITY, NAN, -0.25f, 1000.0f};
    const float out[5] = {1000.0f, -1000.0f, 0.0f, -0.25f, 1000.0f};
    for (int k = 0; k < 5; ++k) {
        fa_sarm_setpoint_frame(&f, 7u, in[k], 1, 0, 9u, 0x12345u);
        (void)flexarm_joint_setpoint_unpack(&m, f.data, f.dlc);
        TEST_ASSERT_EQUAL_FLOAT(out[k], m.sp_position);
        TEST_ASSERT_TRUE(flexarm_joint_setpoint_sp_position_is_in_range(m.sp_position));
        TEST_ASSERT_EQUAL_UINT8(7u, m.sp_joint);
        TEST_ASSERT_EQUAL_UINT16(0x2345u, m.sp_step);
    }
    TEST_ASSERT_FALSE(flexarm_joint_setpoint_sp_position_is_in_range(1000.001f));
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_boot_binds_the_set_and_sends_nothing_before_arm);
    RUN_TEST(test_a_run_streams_every_row_then_holds_the_last);
    RUN_TEST(test_before_t0_the_first_row_holds);
    RUN_TEST(test_arm_needs_every_encoder_at_the_start_pose);
    RUN_TEST(test_stop_holds_the_last_set_point_every_step);
    RUN_TEST(test_divergence_faults_and_holds_without_a_jump);
    RUN_TEST(test_missing_encoders_time_out);
    RUN_TEST(test_encoder_values_fault);
    RUN_TEST(test_every_other_frame_is_counted_or_ignored);
    RUN_TEST(test_lockstep_sync_and_poll);
    RUN_TEST(test_watchdog_faults_a_run_once);
    RUN_TEST(test_late_steps_fault_after_the_tolerated_misses);
    RUN_TEST(test_the_nominal_table_on_request_in_idle);
    RUN_TEST(test_heartbeat_send_failures_and_halt);
    RUN_TEST(test_a_refused_set_faults_and_a_fixed_one_clears);
    RUN_TEST(test_set_point_frames_saturate_to_the_dbc_range);
    return UNITY_END();
}
