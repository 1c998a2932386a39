/* Test fixture of the serial-arm build (header only, also on the Cortex-M4 under QEMU): a joint
 * table set built in the test (a ramp of the corrected set-points, the nominal ones at 0, the
 * tracking bounds), an in-memory port that keeps the last JOINT_SETPOINT of every joint, and
 * first-order-lag joint servos that follow them. JOINT_SETPOINT is decoded here from the bytes
 * (DBC layout), not with the codec. */
#ifndef FLEXARM_TEST_SARM_FIXTURE_H
#define FLEXARM_TEST_SARM_FIXTURE_H

#include <math.h>
#include <string.h>

#include "crc32.h"
#include "flexarm.h"
#include "sarm.h"

#define SX_ROWS 64u

typedef struct {
    uint32_t n, rows;
    float period, t0, bound;
    float sp[SX_ROWS * FA_JOINT_MAX], nom[SX_ROWS * FA_JOINT_MAX], lim[FA_JOINT_MAX];
    int16_t sp_q15[SX_ROWS * FA_JOINT_MAX];
    fa_table_t t[FA_JOINT_TABLE_COUNT];
    const fa_table_t *list[FA_JOINT_TABLE_COUNT];
} sx_set_t;

/* CRC-32 as fa_tables.h defines it, serialised here independently of the core. */
static inline uint32_t sx_crc(const fa_table_t *t)
{
    uint8_t h[56];
    uint32_t w[8];
    size_t bytes = (size_t)t->rows * t->cols * (t->format == FA_FORMAT_Q15 ? 2u : 4u);
    w[0] = t->magic;
    w[1] = (uint32_t)t->schema | ((uint32_t)t->format << 16);
    w[2] = t->id;
    w[3] = t->rows;
    w[4] = t->cols;
    memcpy(&w[5], &t->period_s, 4);
    memcpy(&w[6], &t->t0_s, 4);
    memcpy(&w[7], &t->scale, 4);
    for (int i = 0; i < 8; ++i) {
        for (int b = 0; b < 4; ++b) h[4 * i + b] = (uint8_t)(w[i] >> (8 * b));
    }
    memcpy(h + 32, t->units, 16);
    memcpy(h + 48, t->config_hash, 8);
    return fa_crc32(fa_crc32(0u, h, sizeof h), t->data, bytes);
}

/* Joint k of row r of the corrected ramp: from 0 to -(k+1) * 1e-3 rad over the rows. */
static inline float sx_ramp(const sx_set_t *s, uint32_t r, uint32_t k)
{
    return -(float)(k + 1u) * 1e-3f * (float)r / (float)(s->rows - 1u);
}

static inline void sx_header(sx_set_t *s, int slot, uint32_t rows, const void *data)
{
    static const uint8_t hash[8] = {0x5a, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77};
    fa_table_t *t = &s->t[slot];
    memset(t, 0, sizeof *t);
    t->magic = FA_TABLE_MAGIC;
    t->schema = FA_TABLE_SCHEMA;
    t->format = FA_FORMAT_F32;
    t->id = (uint32_t)FA_JOINT_TABLE_FIRST + (uint32_t)slot;
    t->rows = rows;
    t->cols = s->n;
    t->period_s = s->period;
    t->t0_s = s->t0;
    t->scale = 1.0f;
    for (uint32_t k = 0; k < s->n; ++k) t->units[k] = 'r';
    memcpy(t->config_hash, hash, sizeof hash);
    t->data = data;
}

static inline void sx_recrc(sx_set_t *s)
{
    for (int i = 0; i < (int)FA_JOINT_TABLE_COUNT; ++i) s->t[i].crc32 = sx_crc(&s->t[i]);
}

/* n joints, rows samples at 10 ms from t0, tracking bound 1e-2 rad. */
static inline void sx_build(sx_set_t *s, uint32_t n, uint32_t rows, float t0)
{
    memset(s, 0, sizeof *s);
    s->n = n;
    s->rows = rows;
    s->period = 0.01f;
    s->t0 = t0;
    s->bound = 1e-2f;
    for (uint32_t r = 0; r < rows; ++r) {
        for (uint32_t k = 0; k < n; ++k) {
            s->sp[r * n + k] = sx_ramp(s, r, k);
            s->nom[r * n + k] = 0.0f;
        }
    }
    for (uint32_t k = 0; k < n; ++k) s->lim[k] = s->bound;
    sx_header(s, 0, rows, s->sp);
    sx_header(s, 1, rows, s->nom);
    sx_header(s, 2, 1u, s->lim);
    sx_recrc(s);
    for (int i = 0; i < (int)FA_JOINT_TABLE_COUNT; ++i) s->list[i] = &s->t[i];
}

/* ---- port: frames into the core, the last set-point of every joint out of it ---- */

#define SX_QUEUE 64u

typedef struct {
    fa_frame_t rx[SX_QUEUE];
    uint32_t rx_head, rx_tail;
    float sp[FA_JOINT_MAX];          /* last JOINT_SETPOINT position per joint */
    int hold[FA_JOINT_MAX], nominal[FA_JOINT_MAX];
    uint32_t setpoints, statuses, heartbeats, sp_this_step;
    uint8_t last_sp_seq;
    fa_frame_t last_status, last_heartbeat;
    uint32_t refuse, refused;
    uint64_t now_us, step_cost_us;
    uint8_t control_seq, js_seq[FA_JOINT_MAX];
} sx_port_t;

static inline float sx_le_float(const uint8_t *b)
{
    uint32_t u = (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static inline int sx_send(void *user, const fa_frame_t *f)
{
    sx_port_t *p = (sx_port_t *)user;
    if (p->refuse > 0u) {
        p->refuse--;
        p->refused++;
        return -1;
    }
    if (f->id == FLEXARM_JOINT_SETPOINT_FRAME_ID) {
        uint32_t j = f->data[0] & 0x0Fu;
        p->sp[j] = sx_le_float(&f->data[2]);
        p->hold[j] = (f->data[0] >> 4) & 1;
        p->nominal[j] = (f->data[0] >> 5) & 1;
        p->last_sp_seq = f->data[1];
        p->setpoints++;
        p->sp_this_step++;
    }
    if (f->id == FLEXARM_STATUS_FRAME_ID) { p->last_status = *f; p->statuses++; }
    if (f->id == FLEXARM_HEARTBEAT_FRAME_ID) { p->last_heartbeat = *f; p->heartbeats++; }
    return 0;
}

static inline int sx_recv(void *user, fa_frame_t *f)
{
    sx_port_t *p = (sx_port_t *)user;
    if (p->rx_head == p->rx_tail) return 0;
    *f = p->rx[p->rx_tail++ % SX_QUEUE];
    return 1;
}

static inline uint64_t sx_now(void *user)
{
    sx_port_t *p = (sx_port_t *)user;
    p->now_us += p->step_cost_us;
    return p->now_us;
}

static inline fa_port_t sx_port_make(sx_port_t *p)
{
    fa_port_t port;
    memset(p, 0, sizeof *p);
    port.user = p;
    port.send = sx_send;
    port.recv = sx_recv;
    port.now_us = sx_now;
    return port;
}

static inline void sx_push(sx_port_t *p, const fa_frame_t *f)
{
    p->rx[p->rx_head++ % SX_QUEUE] = *f;
}

/* JOINT_STATE of joint j at position q with sequence counter seq. */
static inline void sx_joint_state(fa_frame_t *f, uint32_t j, float q, uint8_t seq)
{
    struct flexarm_joint_state_t m;
    memset(f, 0, sizeof *f);
    f->id = FLEXARM_JOINT_STATE_FRAME_ID;
    f->dlc = FLEXARM_JOINT_STATE_LENGTH;
    m.js_joint = (uint8_t)j;
    m.js_seq = seq;
    m.js_position = q;
    (void)flexarm_joint_state_pack(f->data, &m, sizeof f->data);
}

static inline void sx_request(fa_sarm_t *c, sx_port_t *p, uint8_t request)
{
    struct flexarm_control_t m;
    fa_frame_t f;
    memset(&f, 0, sizeof f);
    m.request = request;
    m.control_mode = 0u;
    m.control_seq = ++p->control_seq;
    f.id = FLEXARM_CONTROL_FRAME_ID;
    f.dlc = FLEXARM_CONTROL_LENGTH;
    (void)flexarm_control_pack(f.data, &m, sizeof f.data);
    (void)fa_sarm_on_frame(c, &f);
}

/* STATUS fields decoded from the bytes (DBC layout). */
static inline int sx_state(const sx_port_t *p) { return p->last_status.data[0] & 0x0F; }
static inline int sx_fault(const sx_port_t *p) { return p->last_status.data[1] & 0x0F; }

/* ---- first-order-lag servos: q += (1 - exp(-T/tau)) (q_set - q) per step ---- */

typedef struct {
    uint32_t n;
    double q[FA_JOINT_MAX], a;
} sx_servo_t;

static inline void sx_servo_init(sx_servo_t *s, uint32_t n, double tau, double T)
{
    memset(s, 0, sizeof *s);
    s->n = n;
    s->a = 1.0 - exp(-T / tau);
}

/* Every encoder to the core (fresh sequence numbers), one step, the servos follow. */
static inline void sx_loop_step(fa_sarm_t *c, sx_port_t *p, sx_servo_t *s)
{
    fa_frame_t f;
    for (uint32_t j = 0; j < s->n; ++j) {
        sx_joint_state(&f, j, (float)s->q[j], ++p->js_seq[j]);
        (void)fa_sarm_on_frame(c, &f);
    }
    p->sp_this_step = 0u;
    fa_sarm_step(c, p->now_us);
    if (p->sp_this_step > 0u) {
        for (uint32_t j = 0; j < s->n; ++j) s->q[j] += s->a * ((double)p->sp[j] - s->q[j]);
    }
}

#endif
