/* Lockstep SYNC bound and the watchdog outside the step (issue: one SYNC at last + 2^31 - 16
 * froze the loop with the drive on for 999 periods). A SYNC more than FA_SYNC_MAX_AHEAD ahead
 * is stale while the observer runs; fa_watchdog faults and sends 0 V when no step has run for
 * watchdog_us in running or done, and only then. Host, ASan/UBSan and Cortex-M4 (QEMU). */
#include "unity.h"
#include "fixture.h"

static fx_set_t set;
static fa_ctrl_t ctrl;
static fx_port_t io;
static fx_plant_t plant;
static uint32_t sync_step;

void setUp(void) {}
void tearDown(void) {}

static void send_sync(uint32_t step, int expect_step)
{
    struct flexarm_sync_t s;
    fa_frame_t f;
    s.sync_step = step;
    memset(&f, 0, sizeof f);
    f.id = FLEXARM_SYNC_FRAME_ID;
    f.dlc = FLEXARM_SYNC_LENGTH;
    (void)flexarm_sync_pack(f.data, &s, sizeof f.data);
    TEST_ASSERT_EQUAL_INT(expect_step, fa_on_frame(&ctrl, &f));
}

/* One lockstep period of 1 ms on the fixture clock: sensors, SYNC, the step, the plant. */
static void lockstep_period(void)
{
    fa_frame_t f;
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    send_sync(++sync_step, 1);
    io.now_us += 1000u;
    fa_step(&ctrl, io.now_us);
    fx_plant_step(&plant, fx_command_volts(&io));
}

/* Lockstep boot, loop mode, running for `steps` periods (the move starts at 0.5 s). */
static void run(uint32_t steps)
{
    fa_port_t port = fx_port_make(&io);
    fa_frame_t f;
    fa_init(&ctrl, &port, set.list, FA_TABLE_COUNT, 1);
    fx_plant_init(&plant, &set);
    sync_step = 1000u;
    send_sync(sync_step, 1); /* the first SYNC anchors the count */
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    fx_request(&ctrl, &io, FA_REQ_SET_MODE, FA_MODE_LOOP);
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    fx_request(&ctrl, &io, FA_REQ_START, 0);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    for (uint32_t k = 0; k < steps; ++k) lockstep_period();
}

static uint8_t status_fault(void)
{
    struct flexarm_status_t st;
    (void)flexarm_status_unpack(&st, io.last_status.data, io.last_status.dlc);
    return st.fault;
}

static void test_default_bound_is_ten_periods(void)
{
    run(0u);
    TEST_ASSERT_EQUAL_UINT32(1000u, ctrl.period_us);
    TEST_ASSERT_TRUE(ctrl.watchdog_us == (uint64_t)FA_WATCHDOG_PERIODS * 1000u); /* no 64-bit Unity on the M4 */
}

/* A SYNC of last + 2^31 - 16 while running (once a 999-period freeze) is stale; the host's next SYNCs step on. */
static void test_a_far_sync_while_running_is_stale_and_the_loop_goes_on(void)
{
    uint32_t stale, steps;
    run(700u);
    TEST_ASSERT_TRUE(fabs(fx_command_volts(&io)) > 0.01); /* mid-move: the drive is on */
    stale = ctrl.rejected_stale;
    steps = ctrl.step;
    send_sync(sync_step + 0x80000000u - 16u, 0);
    send_sync(sync_step + FA_SYNC_MAX_AHEAD + 1u, 0);
    TEST_ASSERT_EQUAL_UINT32(stale + 2u, ctrl.rejected_stale);
    TEST_ASSERT_EQUAL_UINT32(steps, ctrl.step);
    TEST_ASSERT_EQUAL_UINT32(sync_step, ctrl.sync_step);
    for (uint32_t k = 0; k < 999u; ++k) lockstep_period();
    TEST_ASSERT_EQUAL_UINT32(steps + 999u, ctrl.step);
    TEST_ASSERT_EQUAL(FA_STATE_DONE, ctrl.sup.state);
    /* a jump within the bound (lost SYNCs) is a step */
    sync_step += FA_SYNC_MAX_AHEAD;
    send_sync(sync_step, 1);
}

static void test_any_newer_sync_reanchors_while_idle(void)
{
    fa_port_t port = fx_port_make(&io);
    fa_init(&ctrl, &port, set.list, FA_TABLE_COUNT, 1);
    send_sync(5u, 1);
    send_sync(5u + 0x80000000u - 16u, 1); /* idle: nothing is driven, the count re-anchors */
    send_sync(5u + 0x80000000u - 15u, 1);
    send_sync(5u + 0x80000000u - 16u, 0); /* older: stale in every state */
    TEST_ASSERT_EQUAL_UINT32(1u, ctrl.rejected_stale);
}

/* SYNCs stop while running: nothing until the bound, then the fault and 0 V at once. */
static void test_watchdog_faults_and_sends_zero_volts_when_no_step_runs(void)
{
    uint32_t commands, statuses;
    uint64_t last;
    run(700u);
    TEST_ASSERT_TRUE(fabs(fx_command_volts(&io)) > 0.01);
    last = ctrl.last_step_us;
    TEST_ASSERT_TRUE(io.now_us == last);
    commands = io.commands;
    statuses = io.statuses;
    /* up to the bound: nothing happens */
    TEST_ASSERT_EQUAL_INT(0, fa_watchdog(&ctrl, last + 1u));
    TEST_ASSERT_EQUAL_INT(0, fa_watchdog(&ctrl, last + ctrl.watchdog_us));
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    TEST_ASSERT_EQUAL_UINT32(commands, io.commands);
    /* one microsecond past it: fault, 0 V COMMAND and STATUS out, without a step */
    TEST_ASSERT_EQUAL_INT(1, fa_watchdog(&ctrl, last + ctrl.watchdog_us + 1u));
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    TEST_ASSERT_EQUAL(FA_FAULT_WATCHDOG, ctrl.sup.fault);
    TEST_ASSERT_EQUAL_UINT32(commands + 1u, io.commands);
    TEST_ASSERT_EQUAL_UINT32(statuses + 1u, io.statuses);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
    TEST_ASSERT_EQUAL_UINT8(FA_FAULT_WATCHDOG, status_fault());
    TEST_ASSERT_EQUAL_UINT32(1u, ctrl.watchdog_trips);
    /* latched: later calls send nothing more; steps (SYNCs again) send 0 V */
    TEST_ASSERT_EQUAL_INT(0, fa_watchdog(&ctrl, last + 10u * ctrl.watchdog_us));
    TEST_ASSERT_EQUAL_UINT32(commands + 1u, io.commands);
    lockstep_period();
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
    TEST_ASSERT_EQUAL(FA_FAULT_WATCHDOG, ctrl.sup.fault);
    /* the cause ends with the run: a clear request leaves the fault */
    fx_request(&ctrl, &io, FA_REQ_CLEAR_FAULT, 0);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
}

/* The clock the watchdog runs on is the port's: a watchdog call with an older time (a clock
 * read before the last step) is no reason to fault. */
static void test_watchdog_ignores_times_before_the_last_step(void)
{
    run(10u);
    TEST_ASSERT_EQUAL_INT(0, fa_watchdog(&ctrl, ctrl.last_step_us - 1u));
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
}

static void test_watchdog_counts_from_the_start_request(void)
{
    fa_port_t port = fx_port_make(&io);
    fa_frame_t f;
    fa_init(&ctrl, &port, set.list, FA_TABLE_COUNT, 1);
    fx_plant_init(&plant, &set);
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    send_sync(1u, 1);
    fa_step(&ctrl, io.now_us); /* one step in idle at t = 0 */
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    io.now_us = 5000000u;      /* armed for 5 s without steps: 0 V, nothing to guard */
    TEST_ASSERT_EQUAL_INT(0, fa_watchdog(&ctrl, io.now_us));
    TEST_ASSERT_EQUAL(FA_STATE_ARMED, ctrl.sup.state);
    fx_request(&ctrl, &io, FA_REQ_START, 0);
    TEST_ASSERT_EQUAL_INT(0, fa_watchdog(&ctrl, io.now_us + ctrl.watchdog_us));
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    /* running without a single step for longer than the bound faults too */
    TEST_ASSERT_EQUAL_INT(1, fa_watchdog(&ctrl, io.now_us + ctrl.watchdog_us + 1u));
    TEST_ASSERT_EQUAL(FA_FAULT_WATCHDOG, ctrl.sup.fault);
}

/* Stopped (idle) after driving, then silence: no fault, but the last non-zero COMMAND on the
 * bus is replaced by 0 V once the bound has passed. */
static void test_stop_then_silence_sends_zero_volts_without_fault(void)
{
    uint32_t commands;
    run(700u);
    fx_request(&ctrl, &io, FA_REQ_STOP, 0);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    TEST_ASSERT_TRUE(ctrl.volts_sent != 0.0f);
    commands = io.commands;
    TEST_ASSERT_EQUAL_INT(1, fa_watchdog(&ctrl, ctrl.last_step_us + ctrl.watchdog_us + 1u));
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, ctrl.sup.fault);
    TEST_ASSERT_EQUAL_UINT32(commands + 1u, io.commands);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
    TEST_ASSERT_EQUAL_INT(0, fa_watchdog(&ctrl, ctrl.last_step_us + 2u * ctrl.watchdog_us));
}

static void test_watchdog_without_tables_does_nothing(void)
{
    fa_port_t port = fx_port_make(&io);
    set.t[2].magic = 0u;
    fa_init(&ctrl, &port, set.list, FA_TABLE_COUNT, 1);
    set.t[2].magic = FA_TABLE_MAGIC;
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    TEST_ASSERT_EQUAL_INT(0, fa_watchdog(&ctrl, 1000000000u));
    TEST_ASSERT_EQUAL_UINT32(0u, io.sent);
}

int main(void)
{
    fx_params_t p;
    fx_default_params(&p);
    p.t_end = 1.6;
    fx_build(&set, &p);
    UNITY_BEGIN();
    RUN_TEST(test_default_bound_is_ten_periods);
    RUN_TEST(test_a_far_sync_while_running_is_stale_and_the_loop_goes_on);
    RUN_TEST(test_any_newer_sync_reanchors_while_idle);
    RUN_TEST(test_watchdog_faults_and_sends_zero_volts_when_no_step_runs);
    RUN_TEST(test_watchdog_ignores_times_before_the_last_step);
    RUN_TEST(test_watchdog_counts_from_the_start_request);
    RUN_TEST(test_stop_then_silence_sends_zero_volts_without_fault);
    RUN_TEST(test_watchdog_without_tables_does_nothing);
    return UNITY_END();
}
