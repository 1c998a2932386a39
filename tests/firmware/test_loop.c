/* Closed loop of the core with the plant double of fixture.h (the same discrete model as the
 * tables): tracking of the lambda-output on the nominal model in each mode, and the divergence
 * fault when lambda > lambda0 makes the zero dynamics unstable. */
#include "unity.h"
#include "fixture.h"

static fx_set_t set;
static fa_ctrl_t ctrl;
static fx_port_t io;
static fx_plant_t plant;

void setUp(void) {}
void tearDown(void) {}

typedef struct {
    double max_err;    /* max |y - y_d - corr| of the true plant output while running (m) */
    double final_err;  /* the same at the end (m) */
    double max_volts;
    double max_q;      /* max |q_1| of the plant (m) */
    uint32_t fault_step; /* run step of the first fault, 0 if none */
} run_t;

static void start(fa_mode_t mode)
{
    fa_port_t port = fx_port_make(&io);
    fa_frame_t f;
    fa_init(&ctrl, &port, set.list, FA_TABLE_COUNT, 1);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    fx_plant_init(&plant, &set);
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    fx_request(&ctrl, &io, FA_REQ_SET_MODE, (uint8_t)mode);
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    fx_request(&ctrl, &io, FA_REQ_START, 0);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    TEST_ASSERT_EQUAL(mode, ctrl.sup.mode);
}

static run_t run(uint32_t steps)
{
    run_t r = {0.0, 0.0, 0.0, 0.0, 0u};
    for (uint32_t k = 0; k < steps; ++k) {
        double yr[3], err;
        fx_move(&set.p, plant.t, yr);
        err = fabs(fx_plant_y(&plant) - yr[0] - set.p.corr);
        if (ctrl.sup.state != FA_STATE_FAULT) {
            r.max_err = err > r.max_err ? err : r.max_err;
            r.final_err = err;
        }
        r.max_q = fabs(plant.x[1]) > r.max_q ? fabs(plant.x[1]) : r.max_q;
        fx_loop_step(&ctrl, &io, &plant);
        if (fabs(fx_command_volts(&io)) > r.max_volts) r.max_volts = fabs(fx_command_volts(&io));
        if (ctrl.sup.state == FA_STATE_FAULT && r.fault_step == 0u) r.fault_step = k + 1u;
        if (ctrl.sup.state == FA_STATE_FAULT) TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
    }
    return r;
}

/* Nominal model, lambda = 0.3 < lambda0: the loop tracks the 0.1 m move within 1 % of the
 * stroke against the ramped tip loads, ends within 0.1 mm, and reaches done. */
static void test_loop_tracks_on_nominal_model(void)
{
    fx_params_t p;
    run_t r;
    fx_default_params(&p);
    fx_build(&set, &p);
    TEST_ASSERT_TRUE(set.lambda0 > p.lambda);
    start(FA_MODE_LOOP);
    r = run(set.rows + 100u);
    TEST_ASSERT_EQUAL_UINT32(0u, r.fault_step);
    TEST_ASSERT_EQUAL(FA_STATE_DONE, ctrl.sup.state);
    TEST_ASSERT_TRUE(r.max_err < 0.01 * p.stroke);
    TEST_ASSERT_TRUE(r.final_err < 1e-4);
    TEST_ASSERT_TRUE(r.max_volts > 0.1);            /* it did move the arm */
    TEST_ASSERT_TRUE(r.max_volts < p.supply_V);     /* ... without saturating */
}

/* The correction table shifts the loop's target: the output settles at y_d + corr. */
static void test_loop_adds_the_correction(void)
{
    fx_params_t p;
    run_t r;
    fx_default_params(&p);
    p.corr = 2e-3;
    fx_build(&set, &p);
    start(FA_MODE_LOOP);
    r = run(set.rows + 100u);
    TEST_ASSERT_EQUAL_UINT32(0u, r.fault_step);
    TEST_ASSERT_TRUE(r.final_err < 1e-4);
}

/* Feed-forward alone (the model's full-order inverse) and feed-forward plus loop both track. */
static void test_feedforward_and_both_track(void)
{
    fx_params_t p;
    run_t r;
    fx_default_params(&p);
    fx_build(&set, &p);
    start(FA_MODE_FEEDFORWARD);
    r = run(set.rows);
    TEST_ASSERT_EQUAL_UINT32(0u, r.fault_step);
    TEST_ASSERT_TRUE(r.max_err < 0.01 * p.stroke);
    start(FA_MODE_BOTH);
    r = run(set.rows);
    TEST_ASSERT_EQUAL_UINT32(0u, r.fault_step);
    TEST_ASSERT_TRUE(r.max_err < 0.01 * p.stroke);
    TEST_ASSERT_TRUE(r.final_err < 1e-4);
}

/* The same Q15-stored feed-forward gives the same tracking. */
static void test_feedforward_from_q15_table(void)
{
    fx_params_t p;
    run_t r;
    fx_default_params(&p);
    p.q15_uff = 8.0f;
    fx_build(&set, &p);
    TEST_ASSERT_EQUAL(FA_FORMAT_Q15, set.t[0].format);
    start(FA_MODE_BOTH);
    r = run(set.rows);
    TEST_ASSERT_EQUAL_UINT32(0u, r.fault_step);
    TEST_ASSERT_TRUE(r.final_err < 1e-4);
}

/* lambda = 1 (the tip) > lambda0: the output still tracks at first, but the unstable zero
 * dynamics grow the mode until the bounds trip the divergence fault; the output is then 0 V. */
static void test_divergence_fault_beyond_lambda0(void)
{
    fx_params_t p;
    run_t r;
    fx_default_params(&p);
    p.lambda = 1.0;
    fx_build(&set, &p);
    TEST_ASSERT_TRUE(set.lambda0 < p.lambda);
    start(FA_MODE_LOOP);
    r = run(set.rows);
    TEST_ASSERT_TRUE(r.fault_step > 0u);
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, ctrl.sup.state);
    TEST_ASSERT_EQUAL(FA_FAULT_DIVERGENCE, ctrl.sup.fault);
    TEST_ASSERT_TRUE(r.max_q > 0.5 * set.model.state_max[1]);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)fx_command_volts(&io));
}

/* Just below lambda0 the same move does not fault: the bound is the zero dynamics'. */
static void test_no_divergence_just_below_lambda0(void)
{
    fx_params_t p;
    run_t r;
    fx_default_params(&p);
    fx_build(&set, &p);
    p.lambda = 0.9 * set.lambda0;
    fx_build(&set, &p);
    start(FA_MODE_LOOP);
    r = run(set.rows);
    TEST_ASSERT_EQUAL_UINT32(0u, r.fault_step);
    TEST_ASSERT_TRUE(r.max_err < 0.01 * p.stroke);
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_loop_tracks_on_nominal_model);
    RUN_TEST(test_loop_adds_the_correction);
    RUN_TEST(test_feedforward_and_both_track);
    RUN_TEST(test_feedforward_from_q15_table);
    RUN_TEST(test_divergence_fault_beyond_lambda0);
    RUN_TEST(test_no_divergence_just_below_lambda0);
    return UNITY_END();
}
