/* fa_lockstep_run: the firmware core against the C plant stepper in one call (lockstep_run.h). */
#include "lockstep_run.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "controller.h"
#include "flexarm.h"
#include "plant_step.h"

#define NODE_MAGIC "FAPN"
#define NODE_VERSION 2u

enum { /* i32 header words of the node's plan (fast_node.HEADER_INTS, as plant_node.c) */
    H_NSTEPS, H_NDROP, H_STOP_AT, H_SENSOR_SEQ, H_SYNC_STEP, H_CONTROL_SEQ, H_HANDSHAKE_MAX,
    H_AFTER_FAULT, H_SILENT_MAX, H_ENC_INVALID, H_STRAIN_INVALID, H_FORCE_INVALID,
    H_MOMENT_INVALID, H_COUNT
};
enum { /* f64 header values (fast_node.HEADER_DOUBLES) */
    D_TIMEOUT, D_STRAIN_PER_UNIT, D_VOLTS, D_ENC_LO, D_ENC_HI, D_STRAIN_LO, D_STRAIN_HI,
    D_FORCE_LO, D_FORCE_HI, D_FORCE_SCALE, D_FORCE_OFFSET, D_MOMENT_LO, D_MOMENT_HI,
    D_MOMENT_SCALE, D_MOMENT_OFFSET, D_VOLT_SCALE, D_VOLT_OFFSET, D_COUNT
};

/* The in-process port: frames the core sends are kept for the step that sent them; nothing is
 * ever received through the port (frames go in through fa_on_frame); the clock is virtual. */
typedef struct {
    fa_ctrl_t ctrl;
    uint64_t clock_us;
    int have_command, have_status;
    uint8_t command[8], status[8];
    int32_t h[H_COUNT];
    double d[D_COUNT];
    uint32_t sensor_seq, sync_step, control_seq;
    double volts;
    int fault; /* the fault code of the last STATUS in FAULT */
    sil_plant_t plant;
} run_t;

static int port_send(void *user, const fa_frame_t *f)
{
    run_t *r = (run_t *)user;
    if (f->id == FLEXARM_COMMAND_FRAME_ID && f->dlc == FLEXARM_COMMAND_LENGTH) {
        memcpy(r->command, f->data, 8);
        r->have_command = 1;
    } else if (f->id == FLEXARM_STATUS_FRAME_ID && f->dlc == FLEXARM_STATUS_LENGTH) {
        memcpy(r->status, f->data, 8);
        r->have_status = 1;
    }
    return 0;
}

static int port_recv(void *user, fa_frame_t *f)
{
    (void)user;
    (void)f;
    return 0;
}

static uint64_t port_now(void *user)
{
    return ((const run_t *)user)->clock_us;
}

static int frame(run_t *r, uint32_t id, const uint8_t *data, uint8_t dlc)
{
    fa_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.dlc = dlc;
    memcpy(f.data, data, dlc);
    return fa_on_frame(&r->ctrl, &f);
}

static int64_t sensor_raw(double v, double lo, double hi, double offset, double scale, int32_t invalid)
{
    /* as plant_node.c: Codec._raw_or_invalid, then cantools' scaled -> raw (half to even) */
    if (lo <= v && v <= hi) return (int64_t)nearbyint((v - offset) / scale);
    return invalid;
}

static void send_sensors(run_t *r, const sil_reading_t *rd)
{
    const double *d = r->d;
    const int32_t *h = r->h;
    struct flexarm_sensors_t s;
    uint8_t buf[8];
    r->sensor_seq = (r->sensor_seq + 1u) % 256u;
    s.encoder_counts = (int32_t)sensor_raw((double)rd->encoder_counts, d[D_ENC_LO], d[D_ENC_HI], 0.0, 1.0,
                                           h[H_ENC_INVALID]);
    s.root_strain_raw = (int16_t)sensor_raw(nearbyint(rd->root_strain / d[D_STRAIN_PER_UNIT]), d[D_STRAIN_LO],
                                            d[D_STRAIN_HI], 0.0, 1.0, h[H_STRAIN_INVALID]);
    s.tip_force = (int16_t)sensor_raw(rd->tip_force, d[D_FORCE_LO], d[D_FORCE_HI], d[D_FORCE_OFFSET],
                                      d[D_FORCE_SCALE], h[H_FORCE_INVALID]);
    s.tip_moment = (int16_t)sensor_raw(rd->tip_moment, d[D_MOMENT_LO], d[D_MOMENT_HI], d[D_MOMENT_OFFSET],
                                       d[D_MOMENT_SCALE], h[H_MOMENT_INVALID]);
    s.sensor_seq = (uint8_t)r->sensor_seq;
    (void)flexarm_sensors_pack(buf, &s, sizeof buf);
    (void)frame(r, FLEXARM_SENSORS_FRAME_ID, buf, FLEXARM_SENSORS_LENGTH);
}

static void send_control(run_t *r, uint8_t request, uint8_t mode)
{
    struct flexarm_control_t c;
    uint8_t buf[8];
    r->control_seq = (r->control_seq + 1u) % 256u;
    c.request = request;
    c.control_mode = mode;
    c.control_seq = (uint8_t)r->control_seq;
    (void)flexarm_control_pack(buf, &c, sizeof buf);
    (void)frame(r, FLEXARM_CONTROL_FRAME_ID, buf, FLEXARM_CONTROL_LENGTH);
}

/* One step on the bus (ident's lockstep.run bus_step, plant_node.c lockstep): the request if
 * any, a reading as SENSORS, SYNC and the core's step; the plant advances under the command
 * only when `advance`. Returns the STATUS state (-1: none) or -2 when the noise ran out. */
static int bus_step(run_t *r, int request, uint8_t mode, int advance)
{
    sil_reading_t rd;
    struct flexarm_sync_t s;
    uint8_t buf[8];
    int state = -1;
    if (request >= 0) send_control(r, (uint8_t)request, mode);
    if (sil_plant_read(&r->plant, &rd) != 0) return -2;
    send_sensors(r, &rd);
    r->sync_step++;
    s.sync_step = r->sync_step;
    (void)flexarm_sync_pack(buf, &s, sizeof buf);
    r->have_command = r->have_status = 0;
    if (frame(r, FLEXARM_SYNC_FRAME_ID, buf, FLEXARM_SYNC_LENGTH)) {
        fa_step(&r->ctrl, r->clock_us);
        r->clock_us += r->ctrl.period_us != 0u ? r->ctrl.period_us : 1000u;
    }
    if (r->have_command) {
        struct flexarm_command_t c;
        (void)flexarm_command_unpack(&c, r->command, 8);
        r->volts = (double)c.armature_voltage * r->d[D_VOLT_SCALE] + r->d[D_VOLT_OFFSET];
    }
    if (r->have_status) {
        struct flexarm_status_t st;
        (void)flexarm_status_unpack(&st, r->status, 8);
        state = st.state;
        if (st.state == FLEXARM_STATUS_STATE_FAULT_CHOICE) r->fault = st.fault;
    }
    if (advance) sil_plant_step(&r->plant, r->volts);
    return state;
}

static int load(run_t *r, const void *plan, size_t len, const char **why)
{
    const unsigned char *p = plan, *end = p + len;
    uint32_t version;
    size_t used;
    const size_t head = 8u + sizeof r->h + sizeof r->d;
    if (len < head || memcmp(p, NODE_MAGIC, 4) != 0) {
        *why = "not a node plan";
        return -1;
    }
    memcpy(&version, p + 4, 4);
    if (version != NODE_VERSION) {
        *why = "not a node plan of this version";
        return -1;
    }
    memcpy(r->h, p + 8, sizeof r->h);
    memcpy(r->d, p + 8 + sizeof r->h, sizeof r->d);
    p += head;
    used = sil_plant_load(&r->plant, p, (size_t)(end - p), why);
    if (used == 0) return -1;
    if (r->plant.k != 0u || r->plant.ring_count != 0u || r->plant.draws != 0u) {
        sil_plant_free(&r->plant);
        *why = "the plan's plant has run (a fresh plant is needed)";
        return -1;
    }
    return 0;
}

int fa_lockstep_run(const fa_table_t *const *tables, uint32_t count, const void *plan, size_t len,
                    uint32_t mode, uint32_t steps, uint32_t after_fault, uint32_t cap, double *tip,
                    double *y, double *base, double *volts, uint8_t *state, int32_t info[4],
                    const char **why)
{
    run_t *r = calloc(1, sizeof *r);
    fa_port_t port;
    int st, code = FA_RUN_OK;
    uint32_t k = 0u;
    int32_t fault_step = -1;
    info[0] = 0;
    info[1] = 0;
    info[2] = -1;
    info[3] = 0;
    *why = "ok";
    if (r == NULL) {
        *why = "out of memory";
        return FA_RUN_MEMORY;
    }
    if (load(r, plan, len, why) != 0) {
        free(r);
        return FA_RUN_PLAN;
    }
    port.user = r;
    port.send = port_send;
    port.recv = port_recv;
    port.now_us = port_now;
    fa_init(&r->ctrl, &port, tables, count, 1);
    if (r->ctrl.tables.reason != FA_TR_NONE) {
        info[3] = (int32_t)r->ctrl.tables.reason;
        *why = "the firmware refused the tables";
        code = FA_RUN_TABLES;
        goto done;
    }
    /* the hand-shake: boot -> idle, SET_MODE, readings started again, a still step, ARM */
    if (bus_step(r, -1, 0u, 0) == -2) goto noise;
    if (bus_step(r, FLEXARM_CONTROL_REQUEST_SET_MODE_CHOICE, (uint8_t)mode, 0) == -2) goto noise;
    if ((uint32_t)r->ctrl.sup.mode != mode) {
        *why = "the firmware did not take the mode";
        code = FA_RUN_MODE;
        goto done;
    }
    r->plant.draws = 0u; /* SilArm.reset of a plant that has not moved: its noise from the */
    r->plant.ring_count = 0u; /* first draw again, the latency buffer empty */
    r->plant.ring_head = 0u;
    if (bus_step(r, -1, 0u, 0) == -2) goto noise;
    st = bus_step(r, FLEXARM_CONTROL_REQUEST_ARM_CHOICE, FLEXARM_CONTROL_CONTROL_MODE_UNCHANGED_CHOICE, 0);
    if (st == -2) goto noise;
    if (st != FLEXARM_STATUS_STATE_ARMED_CHOICE) {
        *why = "ARM did not leave the firmware armed";
        code = FA_RUN_ARM;
        goto done;
    }
    for (;;) {
        if (k >= cap) {
            *why = "more steps than rows";
            code = FA_RUN_ROWS;
            goto done;
        }
        tip[k] = r->plant.y[SIL_TIP];
        y[k] = r->plant.y[SIL_POINT];
        base[k] = r->plant.y[SIL_BASE];
        st = bus_step(r, k == 0u ? (int)FLEXARM_CONTROL_REQUEST_START_CHOICE : -1,
                      FLEXARM_CONTROL_CONTROL_MODE_UNCHANGED_CHOICE, 1);
        if (st == -2) goto noise;
        if (st != FLEXARM_STATUS_STATE_RUNNING_CHOICE && st != FLEXARM_STATUS_STATE_DONE_CHOICE &&
            st != FLEXARM_STATUS_STATE_FAULT_CHOICE) {
            *why = "START left the firmware neither running nor done nor in a fault";
            code = FA_RUN_START;
            goto done;
        }
        volts[k] = r->volts;
        state[k] = (uint8_t)st;
        info[0] = (int32_t)(k + 1u);
        if (fault_step < 0 && st == FLEXARM_STATUS_STATE_FAULT_CHOICE) {
            fault_step = (int32_t)k;
            info[1] = r->fault;
            info[2] = fault_step;
        }
        if ((fault_step < 0 && k + 1u >= steps) || (fault_step >= 0 && k - (uint32_t)fault_step >= after_fault)) break;
        ++k;
    }
    goto done;
noise:
    *why = "out of pre-drawn sensor noise (the plan is too short for this run)";
    code = FA_RUN_NOISE;
done:
    sil_plant_free(&r->plant);
    free(r);
    return code;
}
