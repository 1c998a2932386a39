/* Observer, lambda-output law and drive against the model they implement: the observer's
 * prediction is A x + B f + E w and it converges to the plant double from a wrong start; u*
 * gives exactly the asked output acceleration on the model; the drive's volts and force are
 * inverse to each other and hold the back-EMF; the BOTH mode adds the feedback to u_ff. */
#include "unity.h"
#include "fixture.h"

static fx_set_t set;

void setUp(void) {}
void tearDown(void) {}

static void test_prediction_is_the_discrete_model(void)
{
    fa_observer_t o;
    const float w[2] = {0.05f, 0.002f};
    const fa_model_t *m = &set.model;
    float expect[FX_NS];
    fa_observer_reset(&o, m, set.n, 0.01f, w);
    o.x[1] = 1e-3f;
    o.x[set.n] = 0.2f;
    fa_observer_set_force(&o, 0.7f);
    for (uint32_t i = 0; i < set.ns; ++i) {
        double acc = set.Gam[i] * 0.7 + set.Ew[2 * i] * w[0] + set.Ew[2 * i + 1] * w[1];
        for (uint32_t j = 0; j < set.ns; ++j) acc += set.Phi[i * FX_NS + j] * o.x[j];
        expect[i] = (float)acc;
    }
    fa_observer_update(&o, m, NULL, w);
    for (uint32_t i = 0; i < set.ns; ++i) TEST_ASSERT_FLOAT_WITHIN(1e-6f, expect[i], o.x[i]);
}

static void test_observer_converges_to_the_plant(void)
{
    fa_observer_t o;
    fx_plant_t pl;
    const float w0[2] = {0.0f, 0.0f}; /* the loads start at 0 */
    fx_plant_init(&pl, &set);
    pl.x[0] = 0.02;  /* the observer starts at 0 with the modes at rest ... */
    pl.x[1] = 4e-3;  /* ... while the plant is displaced and vibrating */
    fa_observer_reset(&o, &set.model, set.n, 0.0f, w0);
    for (int k = 0; k < 1000; ++k) {
        double volts = 0.5 * sin(0.02 * k), strain = 0.0, wl[2];
        float z[2], w[2];
        double f_applied = fx_force(&set, volts, pl.x[set.n]); /* ZOH force of this period */
        fx_plant_step(&pl, volts);
        fx_loads(&set.p, pl.t, wl); /* measured with the sample, used for the next period */
        w[0] = (float)wl[0];
        w[1] = (float)wl[1];
        for (uint32_t i = 0; i < set.ns; ++i) strain += set.C[FX_NS + i] * pl.x[i];
        z[0] = (float)pl.x[0];
        z[1] = (float)strain;
        fa_observer_set_force(&o, (float)f_applied);
        fa_observer_update(&o, &set.model, z, w);
    }
    for (uint32_t i = 0; i < set.n; ++i) TEST_ASSERT_FLOAT_WITHIN(2e-5f, (float)pl.x[i], o.x[i]);
    {
        float yd, y = fa_observer_output(&o, &set.model, &yd);
        TEST_ASSERT_FLOAT_WITHIN(2e-5f, (float)fx_plant_y(&pl), y);
    }
}

static void test_u_star_gives_the_asked_acceleration(void)
{
    fa_observer_t o;
    const float w[2] = {0.1f, 0.004f};
    const fa_model_t *m = &set.model;
    fa_observer_reset(&o, m, set.n, 0.03f, w);
    o.x[1] = -2e-3f;
    o.x[set.n] = 0.1f;
    o.x[set.n + 1u] = 0.05f;
    for (int k = -3; k <= 3; ++k) {
        float v = 0.7f * (float)k, f = fa_law_u_star(m, &o, v, w);
        float ydd = m->by * f + m->ew[0] * w[0] + m->ew[1] * w[1];
        for (uint32_t i = 0; i < set.ns; ++i) ydd += m->ay[i] * o.x[i];
        TEST_ASSERT_FLOAT_WITHIN(1e-5f, v, ydd);
    }
}

static void test_drive_volts_and_force_are_inverse_with_back_emf(void)
{
    const fa_model_t *m = &set.model;
    /* 1 N at rest: R r1 / K_tau = 0.4 V; at 0.1 m/s the back-EMF K_b v / r1 = 0.5 V adds */
    TEST_ASSERT_FLOAT_WITHIN(1e-6f, 0.4f, fa_drive_volts(m, 1.0f, 0.0f));
    TEST_ASSERT_FLOAT_WITHIN(1e-6f, 0.9f, fa_drive_volts(m, 1.0f, 0.1f));
    TEST_ASSERT_FLOAT_WITHIN(1e-6f, 0.4f, fa_drive_volts_per_newton(m));
    for (int k = -5; k <= 5; ++k) {
        float f = 0.3f * (float)k, v = 0.07f * (float)k;
        TEST_ASSERT_FLOAT_WITHIN(1e-5f, f, fa_drive_force(m, fa_drive_volts(m, f, v), v));
    }
    /* with the armature at 0 V a moving carriage is braked */
    TEST_ASSERT_TRUE(fa_drive_force(m, 0.0f, 0.2f) < 0.0f);
}

static void test_drive_limit_clamps_then_slews(void)
{
    fa_drive_t d = {0.0f};
    fa_model_t m = set.model;
    m.supply_V = 2.0f;
    m.slew_V_per_s = 1000.0f; /* 1 V per ms */
    TEST_ASSERT_EQUAL_FLOAT(1.0f, fa_drive_limit(&d, &m, 5.0f, 1e-3f));
    TEST_ASSERT_EQUAL_FLOAT(2.0f, fa_drive_limit(&d, &m, 5.0f, 1e-3f));
    TEST_ASSERT_EQUAL_FLOAT(2.0f, fa_drive_limit(&d, &m, 5.0f, 1e-3f));
    TEST_ASSERT_EQUAL_FLOAT(1.0f, fa_drive_limit(&d, &m, -9.0f, 1e-3f));
    TEST_ASSERT_EQUAL_FLOAT(0.5f, fa_drive_limit(&d, &m, 0.5f, 1e-3f));
    fa_drive_off(&d);
    TEST_ASSERT_EQUAL_FLOAT(0.0f, d.volts);
}

static void test_modes_of_the_law(void)
{
    fa_observer_t o;
    const float w[2] = {0.0f, 0.0f};
    const fa_model_t *m = &set.model;
    fa_ref_t r = {0.01f, 0.02f, 0.3f, 0.001f, 1.25f};
    float yd_hat, y_hat, fb, loop;
    fa_observer_reset(&o, m, set.n, 0.004f, w);
    o.x[set.n] = 0.01f;
    y_hat = fa_observer_output(&o, m, &yd_hat);
    fb = m->Kd * (r.yd - yd_hat) + m->Kp * (r.y + r.corr - y_hat);
    TEST_ASSERT_FLOAT_WITHIN(1e-6f, fb, fa_law_feedback(m, &r, y_hat, yd_hat));
    TEST_ASSERT_EQUAL_FLOAT(1.25f, fa_law_volts(FA_MODE_FEEDFORWARD, m, &o, &r, w));
    TEST_ASSERT_FLOAT_WITHIN(1e-5f, 1.25f + 0.4f * fb / m->by, fa_law_volts(FA_MODE_BOTH, m, &o, &r, w));
    loop = fa_drive_volts(m, fa_law_u_star(m, &o, r.ydd + fb, w), o.x[set.n]);
    TEST_ASSERT_FLOAT_WITHIN(1e-5f, loop, fa_law_volts(FA_MODE_LOOP, m, &o, &r, w));
}

int main(void)
{
    fx_params_t p;
    fx_default_params(&p);
    p.modes = 2;
    p.t_end = 0.01;
    fx_build(&set, &p);
    UNITY_BEGIN();
    RUN_TEST(test_prediction_is_the_discrete_model);
    RUN_TEST(test_observer_converges_to_the_plant);
    RUN_TEST(test_u_star_gives_the_asked_acceleration);
    RUN_TEST(test_drive_volts_and_force_are_inverse_with_back_emf);
    RUN_TEST(test_drive_limit_clamps_then_slews);
    RUN_TEST(test_modes_of_the_law);
    return UNITY_END();
}
