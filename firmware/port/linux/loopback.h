/* Loopback "double" transport of the Linux port: two in-process frame queues and a host
 * double on the other side, so the binary runs without CAN. The host double is a plant
 * double on the MODEL table's own discrete model (x+ = A x + B f, no tip loads), driven by
 * the COMMAND frames through the drive model, that sends quantized SENSORS frames, the
 * control requests set mode / arm / start at its first steps, and a SYNC per step in
 * lockstep. */
#ifndef FLEXARM_LINUX_LOOPBACK_H
#define FLEXARM_LINUX_LOOPBACK_H

#include "controller.h"

#define FA_LOOPBACK_QUEUE 256u

typedef struct {
    fa_frame_t q[FA_LOOPBACK_QUEUE];
    uint32_t head, tail;
    unsigned long dropped;
} fa_queue_t;

typedef struct {
    fa_queue_t to_fw, to_host;
    const fa_model_t *m;
    uint32_t n;
    float period_s;
    float x[FA_MODEL_MAX_STATE]; /* plant state */
    float volts;                 /* last COMMAND */
    uint32_t host_step;
    uint32_t sync_stop;          /* lockstep: no SYNC after the sync_stop-th (0: never stop) */
    uint8_t mode;
    uint8_t sensor_seq, control_seq;
    uint32_t commands, statuses, heartbeats;
} fa_loopback_t;

/* Bind to a checked table set; the host double will request `mode`. */
void fa_loopback_init(fa_loopback_t *lb, const fa_table_set_t *tables, fa_mode_t mode);

/* fa_port_t callbacks (user = fa_loopback_t *): the firmware's side of the queues. */
int fa_loopback_send(void *user, const fa_frame_t *frame);
int fa_loopback_recv(void *user, fa_frame_t *frame);

/* One host-double period: read the firmware's frames, advance the plant under the last
 * command, send sensors (and requests, and SYNC when lockstep, up to sync_stop). */
void fa_loopback_host_tick(fa_loopback_t *lb, int lockstep);

/* Only read the firmware's frames (the last COMMAND's volts into lb->volts). */
void fa_loopback_read(fa_loopback_t *lb);

/* True lambda-output of the plant double. */
float fa_loopback_output(const fa_loopback_t *lb);

#endif
