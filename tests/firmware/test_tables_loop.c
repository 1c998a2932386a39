/* The committed tables (tables/, written by `flexarm tables`) in the core: they pass the boot
 * check, the heartbeat reports their lambda and lambda0, and the LOOP mode on a plant double
 * of their own MODEL (x+ = A x + B f, sensors C x quantized as the DBC sends them, no tip loads)
 * tracks y_ref + corr to 1 % of the move and reaches done, as lambda < lambda0 requires. */
#include "unity.h"
#include "controller.h"
#include "flexarm.h"

#include <math.h>
#include <string.h>

#include "../../tables/fa_table_u_ff.c"
#include "../../tables/fa_table_w_b_ref.c"
#include "../../tables/fa_table_y_ref.c"
#include "../../tables/fa_table_correction.c"
#include "../../tables/fa_table_model.c"
#include "../../tables/fa_table_ident.c"
#include "../../tables/fa_tables_index.c"

static fa_ctrl_t ctrl;
static uint32_t sent;
static fa_frame_t last_command;
static double x[FA_MODEL_MAX_STATE];
static uint8_t seq;

void setUp(void) {}
void tearDown(void) {}

static int port_send(void *user, const fa_frame_t *f)
{
    (void)user;
    if (f->id == FLEXARM_COMMAND_FRAME_ID) last_command = *f;
    sent++;
    return 0;
}
static int port_recv(void *user, fa_frame_t *f) { (void)user; (void)f; return 0; }
static uint64_t port_now(void *user) { (void)user; return 0u; }

static void boot(void)
{
    fa_port_t port = {NULL, port_send, port_recv, port_now};
    fa_init(&ctrl, &port, fa_tables, FA_TABLE_COUNT, 0);
}

static void feed_sensors(const fa_model_t *m, uint32_t ns)
{
    struct flexarm_sensors_t s;
    fa_frame_t f;
    double strain = 0.0;
    for (uint32_t i = 0; i < ns; ++i) strain += m->C[FA_MODEL_MAX_STATE + i] * x[i];
    s.encoder_counts = (int32_t)lround(x[0] / m->encoder_m_per_count);
    s.root_strain_raw = (int16_t)lround(strain / m->strain_per_unit);
    s.tip_force = 0;
    s.tip_moment = 0;
    s.sensor_seq = ++seq;
    memset(&f, 0, sizeof f);
    f.id = FLEXARM_SENSORS_FRAME_ID;
    f.dlc = FLEXARM_SENSORS_LENGTH;
    (void)flexarm_sensors_pack(f.data, &s, sizeof f.data);
    (void)fa_on_frame(&ctrl, &f);
}

static void control(uint8_t request, uint8_t mode)
{
    static uint8_t cseq;
    struct flexarm_control_t c = {request, mode, ++cseq};
    fa_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = FLEXARM_CONTROL_FRAME_ID;
    f.dlc = FLEXARM_CONTROL_LENGTH;
    (void)flexarm_control_pack(f.data, &c, sizeof f.data);
    (void)fa_on_frame(&ctrl, &f);
}

static void test_tables_pass_the_boot_check(void)
{
    boot();
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, ctrl.sup.state);
    TEST_ASSERT_NOT_NULL(ctrl.model);
    TEST_ASSERT_TRUE(ctrl.n >= 1u && ctrl.n <= FA_MODEL_MAX_N);
    TEST_ASSERT_TRUE(ctrl.period_s > 0.0f);
    TEST_ASSERT_TRUE(ctrl.end_step >= fa_table_y_ref.rows);
}

static void test_loop_tracks_on_the_tables_own_model(void)
{
    const fa_model_t *m;
    uint32_t ns;
    double max_err = 0.0, y_span = 0.0;
    boot();
    m = ctrl.model;
    TEST_ASSERT_NOT_NULL(m);
    TEST_ASSERT_TRUE(m->lambda < m->lambda0); /* the host refuses to write tables otherwise */
    ns = 2u * ctrl.n;
    memset(x, 0, sizeof x);
    feed_sensors(m, ns);
    control(FLEXARM_CONTROL_REQUEST_SET_MODE_CHOICE, FLEXARM_CONTROL_CONTROL_MODE_LOOP_CHOICE);
    control(FLEXARM_CONTROL_REQUEST_ARM_CHOICE, 0);
    control(FLEXARM_CONTROL_REQUEST_START_CHOICE, 0);
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, ctrl.sup.state);
    for (uint32_t k = 0; k < ctrl.end_step + 50u; ++k) {
        double xn[FA_MODEL_MAX_STATE], y = 0.0, f, volts;
        fa_step(&ctrl, 0u);
        TEST_ASSERT_TRUE(ctrl.sup.state != FA_STATE_FAULT);
        for (uint32_t i = 0; i < ctrl.n; ++i) y += m->cy[i] * x[i];
        if (fabs(ctrl.ref.y) > y_span) y_span = fabs(ctrl.ref.y);
        if (fabs(y - ctrl.ref.y - ctrl.ref.corr) > max_err) max_err = fabs(y - ctrl.ref.y - ctrl.ref.corr);
        volts = (int16_t)(last_command.data[0] | (last_command.data[1] << 8)) * 0.001;
        f = fa_drive_force(m, (float)volts, (float)x[ctrl.n]);
        for (uint32_t i = 0; i < ns; ++i) {
            double acc = m->B[i] * f;
            for (uint32_t j = 0; j < ns; ++j) acc += m->A[i * FA_MODEL_MAX_STATE + j] * x[j];
            xn[i] = acc;
        }
        memcpy(x, xn, sizeof(double) * ns);
        feed_sensors(m, ns);
    }
    TEST_ASSERT_EQUAL(FA_STATE_DONE, ctrl.sup.state);
    TEST_ASSERT_TRUE(y_span > 0.0);
    TEST_ASSERT_TRUE(max_err < 0.01 * y_span);
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_tables_pass_the_boot_check);
    RUN_TEST(test_loop_tracks_on_the_tables_own_model);
    return UNITY_END();
}
