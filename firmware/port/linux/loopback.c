#include "loopback.h"

#include <string.h>

#include "drive.h"
#include "flexarm.h"

static int push(fa_queue_t *q, const fa_frame_t *f)
{
    if (q->head - q->tail >= FA_LOOPBACK_QUEUE) {
        q->dropped++;
        return -1;
    }
    q->q[q->head++ % FA_LOOPBACK_QUEUE] = *f;
    return 0;
}

static int pop(fa_queue_t *q, fa_frame_t *f)
{
    if (q->head == q->tail) return 0;
    *f = q->q[q->tail++ % FA_LOOPBACK_QUEUE];
    return 1;
}

void fa_loopback_init(fa_loopback_t *lb, const fa_table_set_t *tables, fa_mode_t mode)
{
    memset(lb, 0, sizeof *lb);
    lb->m = (const fa_model_t *)tables->by_id[FA_TABLE_MODEL]->data;
    lb->n = (uint32_t)lb->m->n;
    lb->period_s = tables->by_id[FA_TABLE_Y_REF]->period_s;
    lb->mode = (uint8_t)mode;
}

int fa_loopback_send(void *user, const fa_frame_t *frame)
{
    return push(&((fa_loopback_t *)user)->to_host, frame);
}

int fa_loopback_recv(void *user, fa_frame_t *frame)
{
    return pop(&((fa_loopback_t *)user)->to_fw, frame);
}

/* Nearest code of a signed signal of `bits` bits; beyond its range the invalid code (the most
 * negative one), as a real sensor interface reports over-range. */
static long code(float v, unsigned bits)
{
    long max = (1L << (bits - 1u)) - 1L;
    float r = v < 0.0f ? v - 0.5f : v + 0.5f;
    if (!(r > (float)-max - 1.0f && r < (float)max + 1.0f)) return -max - 1L;
    return (long)r;
}

static void send_request(fa_loopback_t *lb, uint8_t request)
{
    struct flexarm_control_t m;
    fa_frame_t f;
    memset(&f, 0, sizeof f);
    m.request = request;
    m.control_mode = lb->mode;
    m.control_seq = ++lb->control_seq;
    f.id = FLEXARM_CONTROL_FRAME_ID;
    f.dlc = FLEXARM_CONTROL_LENGTH;
    (void)flexarm_control_pack(f.data, &m, sizeof f.data);
    (void)push(&lb->to_fw, &f);
}

static void send_sensors(fa_loopback_t *lb)
{
    const fa_model_t *m = lb->m;
    uint32_t ns = 2u * lb->n;
    struct flexarm_sensors_t s;
    fa_frame_t f;
    float strain = 0.0f;
    for (uint32_t i = 0; i < ns; ++i) strain += m->C[FA_MODEL_MAX_STATE + i] * lb->x[i];
    memset(&f, 0, sizeof f);
    s.encoder_counts = (int32_t)code(lb->x[0] / m->encoder_m_per_count, 18u);
    s.root_strain_raw = (int16_t)code(strain / m->strain_per_unit, 14u);
    s.tip_force = 0;
    s.tip_moment = 0;
    s.sensor_seq = ++lb->sensor_seq;
    f.id = FLEXARM_SENSORS_FRAME_ID;
    f.dlc = FLEXARM_SENSORS_LENGTH;
    (void)flexarm_sensors_pack(f.data, &s, sizeof f.data);
    (void)push(&lb->to_fw, &f);
}

static void send_sync(fa_loopback_t *lb)
{
    struct flexarm_sync_t s;
    fa_frame_t f;
    memset(&f, 0, sizeof f);
    s.sync_step = lb->host_step;
    f.id = FLEXARM_SYNC_FRAME_ID;
    f.dlc = FLEXARM_SYNC_LENGTH;
    (void)flexarm_sync_pack(f.data, &s, sizeof f.data);
    (void)push(&lb->to_fw, &f);
}

static void read_firmware(fa_loopback_t *lb)
{
    fa_frame_t f;
    while (pop(&lb->to_host, &f)) {
        if (f.id == FLEXARM_COMMAND_FRAME_ID) {
            struct flexarm_command_t c;
            (void)flexarm_command_unpack(&c, f.data, f.dlc);
            lb->volts = flexarm_command_armature_voltage_decode(c.armature_voltage);
            lb->commands++;
        } else if (f.id == FLEXARM_STATUS_FRAME_ID) {
            lb->statuses++;
        } else if (f.id == FLEXARM_HEARTBEAT_FRAME_ID) {
            lb->heartbeats++;
        }
    }
}

static void advance_plant(fa_loopback_t *lb)
{
    const fa_model_t *m = lb->m;
    uint32_t ns = 2u * lb->n;
    float xn[FA_MODEL_MAX_STATE] = {0.0f};
    float f = fa_drive_force(m, lb->volts, lb->x[lb->n]);
    for (uint32_t i = 0; i < ns; ++i) {
        float acc = m->B[i] * f;
        for (uint32_t j = 0; j < ns; ++j) acc += m->A[i * FA_MODEL_MAX_STATE + j] * lb->x[j];
        xn[i] = acc;
    }
    memcpy(lb->x, xn, sizeof(float) * ns);
}

void fa_loopback_read(fa_loopback_t *lb)
{
    read_firmware(lb);
}

void fa_loopback_host_tick(fa_loopback_t *lb, int lockstep)
{
    read_firmware(lb);
    if (lb->host_step > 0u) advance_plant(lb);
    lb->host_step++;
    send_sensors(lb);
    if (lb->host_step == 1u) send_request(lb, FLEXARM_CONTROL_REQUEST_SET_MODE_CHOICE);
    if (lb->host_step == 2u) send_request(lb, FLEXARM_CONTROL_REQUEST_ARM_CHOICE);
    if (lb->host_step == 3u) send_request(lb, FLEXARM_CONTROL_REQUEST_START_CHOICE);
    if (lockstep && (lb->sync_stop == 0u || lb->host_step <= lb->sync_stop)) send_sync(lb);
}

float fa_loopback_output(const fa_loopback_t *lb)
{
    float y = 0.0f;
    for (uint32_t i = 0; i < lb->n; ++i) y += lb->m->cy[i] * lb->x[i];
    return y;
}
