/* The serial-arm controller (sarm.h) under tests/firmware/fuzz_core.c: header bit 4 selects it.
 * Bits 0-1 then pick the joint set (0: 3 joints from t0 = 0, 1: 8 joints from t0 = 50 ms,
 * 2: the 3-joint set stored as Q15, 3: the 3-joint set corrupted by the next 7 bytes), bit 2
 * lockstep. Operations (value % 11): raw frame, joint states, control request, step, poll, SYNC,
 * watchdog, run with servos, halt, stream choice, quick arm and start. Invariants (abort: a
 * finding):
 *
 *   - no JOINT_SETPOINT before the first arm; every one has DLC 8, a joint index below the
 *     table's joints, a finite position within the DBC range;
 *   - in every state but armed, running and done the set-point is the one sent before with the
 *     hold flag set (stop and fault hold, never move a joint);
 *   - consecutive set-points of a joint never differ by more than its tracking bound;
 *   - STATUS carries the supervisor's state and fault; a fault stays latched until an accepted
 *     CLEAR_FAULT, into idle;
 *   - while active, never FA_SENSOR_TIMEOUT_STEPS steps without every joint's encoder; a late
 *     watchdog call while running or done leaves a fault. */
#ifndef FLEXARM_FUZZ_SARM_H
#define FLEXARM_FUZZ_SARM_H

#include "sarm_fixture.h"

static sx_set_t sz_set3, sz_set8, sz_set_q15, sz_copy;

typedef struct {
    fa_sarm_t c;
    uint64_t now;
    uint32_t sync;
    fa_frame_t q[16];
    uint32_t qh, qt;
    float last[FA_JOINT_MAX];   /* last set-point seen per joint */
    uint32_t seen;              /* joints with a set-point seen */
    double servo[FA_JOINT_MAX];
    uint8_t js_seq[FA_JOINT_MAX];
    int clear_seen;
} sz_t;

static sz_t sz;
/* Frames into the serial controller, counted apart from frames_total (the rack controller's,
 * make fuzz's goal), so that the serial inputs do not shorten the rack's share of a run. */
static unsigned long long serial_frames;

static void sz_init_sets(void)
{
    sx_build(&sz_set3, 3u, 40u, 0.0f);
    sx_build(&sz_set8, 8u, 30u, 0.05f);
    sx_build(&sz_set_q15, 3u, 40u, 0.0f);
    for (uint32_t i = 0; i < sz_set_q15.rows * 3u; ++i) {
        sz_set_q15.sp_q15[i] = (int16_t)lrintf(sz_set_q15.sp[i] / 4e-3f * 32768.0f);
    }
    sz_set_q15.t[0].format = FA_FORMAT_Q15;
    sz_set_q15.t[0].scale = 4e-3f;
    sz_set_q15.t[0].data = sz_set_q15.sp_q15;
    sx_recrc(&sz_set_q15);
}

/* The 3-joint set with one field or value changed (7 bytes), the CRC taken again or not. */
static void sz_corrupt(in_t *in)
{
    uint8_t which = byte(in) % FA_JOINT_TABLE_COUNT, what = byte(in), flags = byte(in);
    uint32_t value = word(in);
    fa_table_t *t;
    sx_build(&sz_copy, 3u, 40u, 0.0f);
    t = &sz_copy.t[which];
    switch (what % 12u) {
    case 0: t->magic ^= value; break;
    case 1: t->id = value % 24u; break;
    case 2: t->format = (uint16_t)(value % 3u); break;
    case 3: t->rows = (flags & 2u) ? value : t->rows + (value % 8u) - 4u; break;
    case 4: t->cols = value % 10u; break;
    case 5: memcpy(&t->period_s, &value, 4); break;
    case 6: memcpy(&t->t0_s, &value, 4); break;
    case 7: memcpy(&t->scale, &value, 4); break;
    case 8: t->units[value % 16u] ^= (char)(value >> 8); break;
    case 9: t->config_hash[value % 8u] ^= (uint8_t)(value >> 8) | 1u; break;
    default: { /* one data value: raw bits (NaN, inf, a jump) */
        float *d = which == 0u ? sz_copy.sp : which == 1u ? sz_copy.nom : sz_copy.lim;
        uint32_t n = which == 2u ? 3u : 120u;
        memcpy(&d[(value >> 16) % n], &value, 4);
    } }
    /* the CRC again over data that lies in the copy (the check bounds rows and cols itself) */
    if ((flags & 1u) && t->rows <= 40u && t->cols <= 3u && (t->format == FA_FORMAT_F32 || t->format == FA_FORMAT_Q15)) {
        t->crc32 = sx_crc(t);
    }
}

static int sz_send(void *user, const fa_frame_t *f)
{
    fa_sarm_t *c = &((sz_t *)user)->c;
    if (f->id == FLEXARM_JOINT_SETPOINT_FRAME_ID) {
        struct flexarm_joint_setpoint_t m;
        uint32_t j;
        int stream = c->sup.state == FA_STATE_ARMED || fa_sup_driving(&c->sup);
        CHECK(f->dlc == FLEXARM_JOINT_SETPOINT_LENGTH);
        CHECK(flexarm_joint_setpoint_unpack(&m, f->data, f->dlc) == 0);
        j = m.sp_joint;
        CHECK(j < c->n && c->have_sent);
        CHECK(fa_isfinite(m.sp_position) && flexarm_joint_setpoint_sp_position_is_in_range(m.sp_position));
        if (!stream) CHECK(m.sp_hold == 1u && (sz.seen >> j & 1u) && m.sp_position == sz.last[j]);
        if (sz.seen >> j & 1u) CHECK(fabsf(m.sp_position - sz.last[j]) <= c->bound[j] * (1.0f + 1e-5f) + 1e-7f);
        sz.last[j] = m.sp_position;
        sz.seen |= 1u << j;
    } else if (f->id == FLEXARM_STATUS_FRAME_ID) {
        struct flexarm_status_t m;
        CHECK(flexarm_status_unpack(&m, f->data, f->dlc) == 0);
        CHECK(m.state == (uint8_t)c->sup.state && m.fault == (uint8_t)c->sup.fault);
    }
    return 0;
}

static int sz_recv(void *user, fa_frame_t *f)
{
    sz_t *z = (sz_t *)user;
    if (z->qh == z->qt) return 0;
    *f = z->q[z->qt++ % 16u];
    return 1;
}

static uint64_t sz_now(void *user)
{
    return ((sz_t *)user)->now;
}

static int sz_feed(const fa_frame_t *f)
{
    serial_frames++;
    if (f->id == FLEXARM_CONTROL_FRAME_ID && f->dlc == FLEXARM_CONTROL_LENGTH && f->data[0] == FA_REQ_CLEAR_FAULT) {
        sz.clear_seen = 1;
    }
    return fa_sarm_on_frame(&sz.c, f);
}

static void sz_joint(fa_frame_t *f, uint32_t j, float q, int stale)
{
    if (!stale) sz.js_seq[j % FA_JOINT_MAX]++;
    sx_joint_state(f, j, q, sz.js_seq[j % FA_JOINT_MAX]);
}

static void sz_check_bounds(void)
{
    fa_sarm_t *c = &sz.c;
    if (fa_sup_active(&c->sup)) CHECK(c->sensors_missed < FA_SENSOR_TIMEOUT_STEPS);
    if (c->sup.state != FA_STATE_FAULT) CHECK(c->sup.fault == FA_FAULT_NONE);
}

static void sz_step(uint32_t late_us)
{
    uint64_t release = sz.now;
    sz.now += (sz.c.period_us != 0u ? sz.c.period_us : 1000u) + late_us;
    fa_sarm_step(&sz.c, release);
    sz_check_bounds();
    for (uint32_t j = 0; j < sz.c.n; ++j) {
        if (sz.seen >> j & 1u) sz.servo[j] += 0.8 * ((double)sz.last[j] - sz.servo[j]);
    }
}

static void sz_encoders(int drop_joint)
{
    fa_frame_t f;
    for (uint32_t j = 0; j < sz.c.n; ++j) {
        if ((int)j == drop_joint) continue;
        sz_joint(&f, j, (float)sz.servo[j], 0);
        (void)sz_feed(&f);
    }
}

static void sz_raw(in_t *in, fa_frame_t *f)
{
    static const uint32_t ids[] = {FLEXARM_SYNC_FRAME_ID, FLEXARM_JOINT_STATE_FRAME_ID, FLEXARM_CONTROL_FRAME_ID,
                                   FLEXARM_WRENCH_FRAME_ID, FLEXARM_JOINT_SETPOINT_FRAME_ID, FLEXARM_SENSORS_FRAME_ID,
                                   0x7FFu, FLEXARM_JOINT_STATE_FRAME_ID | FA_FRAME_EXT,
                                   FLEXARM_WRENCH_FRAME_ID | FA_FRAME_RTR};
    uint8_t sel = byte(in);
    f->id = sel < 200u ? ids[sel % (sizeof ids / sizeof ids[0])] : word(in);
    f->dlc = byte(in);
    if (sel < 150u) f->dlc %= 9u;
    for (int i = 0; i < 8; ++i) f->data[i] = byte(in);
}

static void sz_op(in_t *in, int lockstep)
{
    fa_frame_t f;
    uint8_t op = byte(in) % 11u;
    switch (op) {
    case 0: sz_raw(in, &f); if (sz_feed(&f) && lockstep) sz_step(0u); break;
    case 1: { /* one joint state: offset from the servo, NaN, out of range, stale */
        uint8_t j = byte(in), a = byte(in), b = byte(in);
        float q = (float)sz.servo[j % FA_JOINT_MAX] + (float)(int8_t)a * ((b & 1u) ? 1e-2f : 1e-4f);
        if ((b & 0x06u) == 0x06u) q = (b & 0x08u) ? NAN : 2000.0f;
        sz_joint(&f, j % 10u, q, (b & 0x80u) != 0u);
        (void)sz_feed(&f);
        break;
    }
    case 2: { /* control: any request, sometimes stale */
        uint8_t r = byte(in);
        struct flexarm_control_t m;
        memset(&f, 0, sizeof f);
        f.id = FLEXARM_CONTROL_FRAME_ID;
        f.dlc = FLEXARM_CONTROL_LENGTH;
        m.request = r % 7u;
        m.control_mode = byte(in) % 5u;
        m.control_seq = (uint8_t)(sz.c.control_seq + ((r & 0x80u) ? 0u : 1u));
        (void)flexarm_control_pack(f.data, &m, sizeof f.data);
        (void)sz_feed(&f);
        break;
    }
    case 3: sz_step((uint32_t)byte(in) * ((byte(in) & 1u) ? 1000u : 10u)); break;
    case 4: { /* poll */
        uint8_t k = byte(in) % 9u, max = byte(in) % 12u;
        for (uint8_t i = 0; i < k && sz.qh - sz.qt < 16u; ++i) sz_raw(in, &sz.q[sz.qh++ % 16u]);
        serial_frames += (sz.qh - sz.qt) < max ? (sz.qh - sz.qt) : max;
        if (fa_sarm_poll(&sz.c, max) > 0u && lockstep) sz_step(0u);
        break;
    }
    case 5: { /* SYNC ahead */
        uint8_t d = byte(in);
        struct flexarm_sync_t m;
        uint32_t to = (d & 0x80u) ? sz.sync + word(in) : sz.sync + (d % 12u);
        memset(&f, 0, sizeof f);
        f.id = FLEXARM_SYNC_FRAME_ID;
        f.dlc = FLEXARM_SYNC_LENGTH;
        m.sync_step = to;
        (void)flexarm_sync_pack(f.data, &m, sizeof f.data);
        if (sz_feed(&f)) { sz.sync = to; sz_step(0u); }
        break;
    }
    case 6: { /* watchdog */
        fa_sarm_t *c = &sz.c;
        int late, driving = fa_sup_driving(&c->sup);
        sz.now += (uint64_t)byte(in) * (c->period_us ? c->period_us : 1000u) / 2u;
        late = sz.now - c->last_step_us > c->watchdog_us && sz.now >= c->last_step_us;
        (void)fa_sarm_watchdog(c, sz.now);
        if (late && driving && c->period_us != 0u) CHECK(c->sup.state == FA_STATE_FAULT);
        break;
    }
    case 7: { /* run: encoders (one joint sometimes dropped), SYNC in lockstep, a step, n times */
        uint8_t n = byte(in), drop = byte(in);
        for (uint32_t k = 0; k < (uint32_t)n * 4u; ++k) {
            sz_encoders(drop != 0u && k % (drop | 1u) == 0u ? (int)(drop % 8u) : -1);
            if (lockstep) {
                struct flexarm_sync_t m;
                memset(&f, 0, sizeof f);
                f.id = FLEXARM_SYNC_FRAME_ID;
                f.dlc = FLEXARM_SYNC_LENGTH;
                m.sync_step = ++sz.sync;
                (void)flexarm_sync_pack(f.data, &m, sizeof f.data);
                if (sz_feed(&f)) sz_step(0u);
            } else {
                sz_step(0u);
            }
        }
        break;
    }
    case 8: fa_sarm_halt(&sz.c); sz_check_bounds(); break;
    case 9: (void)fa_sarm_set_nominal(&sz.c, byte(in) & 1u); break;
    default: { /* encoders, arm, start */
        struct flexarm_control_t m;
        sz_encoders(-1);
        for (uint8_t r = FA_REQ_ARM; r <= FA_REQ_START; ++r) {
            memset(&f, 0, sizeof f);
            f.id = FLEXARM_CONTROL_FRAME_ID;
            f.dlc = FLEXARM_CONTROL_LENGTH;
            m.request = r;
            m.control_mode = 0u;
            m.control_seq = (uint8_t)(sz.c.control_seq + 1u);
            (void)flexarm_control_pack(f.data, &m, sizeof f.data);
            (void)sz_feed(&f);
        }
        break;
    }
    }
}

static int fuzz_sarm(in_t *in, uint8_t head)
{
    int lockstep = (head & 4u) != 0u;
    fa_port_t port = {&sz, sz_send, sz_recv, sz_now};
    const fa_table_t *const *list;
    memset(&sz, 0, sizeof sz);
    sz.now = 1000000u;
    fa_table_region_t region = {&sz_copy, &sz_copy + 1}; /* the corrupted copy, as on a target */
    switch (head & 3u) {
    case 0: list = sz_set3.list; break;
    case 1: list = sz_set8.list; break;
    case 2: list = sz_set_q15.list; break;
    default: sz_corrupt(in); list = sz_copy.list; break;
    }
    fa_sarm_init_in(&sz.c, &port, list, FA_JOINT_TABLE_COUNT, lockstep, (head & 3u) == 3u ? &region : NULL);
    if (sz.c.n == 0u) CHECK(sz.c.sup.state == FA_STATE_FAULT && sz.c.tables.reason != FA_JR_NONE);
    while (in->n > 0u) {
        fa_state_t before = sz.c.sup.state;
        sz.clear_seen = 0;
        sz_op(in, lockstep);
        if (before == FA_STATE_FAULT && sz.c.sup.state != FA_STATE_FAULT) {
            CHECK(sz.clear_seen && sz.c.sup.state == FA_STATE_IDLE);
        }
    }
    return 0;
}

#endif
