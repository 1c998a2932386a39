/* The serial-arm controller (the flexarm-serial build): streams the joint set-point table of a
 * dh_arm config to the joint drives over CAN, under the rack arm's supervisor. The whole state
 * is one struct, passed first to every call; I/O through the port (port.h).
 *
 *   fa_sarm_init(c, port, tables, n, lockstep)   check the joint set (sarm_tables.h), boot
 *   fa_sarm_on_frame(c, frame)   one received frame (untrusted); 1 for a fresh SYNC in lockstep
 *   fa_sarm_poll(c, max)         up to max frames from the port through fa_sarm_on_frame
 *   fa_sarm_step(c, release_us)  one step: encoders -> checks -> set-points -> frames
 *   fa_sarm_watchdog(c, now_us)  outside the step: fault when no step ran for the bound
 *
 * What the joints are sent (one JOINT_SETPOINT per joint per step, at the tables' period):
 *   boot, idle before the first arm   nothing (each drive holds where it is)
 *   armed                             the streamed table's first row (ARM is refused unless
 *                                     every encoder, and the set-point held from an earlier
 *                                     run, lies within its tracking bound of it)
 *   running                           row k - t0 / period at run step k (steps since START):
 *                                     the first row before t0, the last after the end; the
 *                                     table's period is the step's, so rows are sent as stored
 *   done                              the last row
 *   after STOP, in FAULT, and in idle after a cleared fault: the last set-point sent, hold
 *   flag set, every step: a stop or a fault never moves a joint, and no step sends a jump.
 * The streamed table is JOINT_SETPOINT (corrected) or JOINT_NOMINAL, chosen locally in idle
 * (fa_sarm_set_nominal; CONTROL's set_mode is not for this build: rejected, counted).
 *
 * Faults: a joint's encoder farther than its bound from the set-point last sent while running
 * or done (DIVERGENCE); no fresh JOINT_STATE of every joint for FA_SENSOR_TIMEOUT_STEPS steps
 * while armed, running or done (SENSOR_TIMEOUT); an encoder beyond its DBC range (SENSOR_RANGE)
 * or NaN/inf (NONFINITE); deadline misses and the watchdog as in the rack build. Frames: SYNC
 * and CONTROL as in the rack build; JOINT_STATE with a joint index >= the table's joints is
 * rejected_id, a stale one rejected_stale; WRENCH (for the host) is ignored; every other id
 * rejected_id, a known id with a wrong DLC rejected_dlc.
 *
 * Work per call is bounded: fa_sarm_step is O(joints) <= 8, fa_sarm_poll O(max). */
#ifndef FLEXARM_SARM_H
#define FLEXARM_SARM_H

#include "controller.h"
#include "fa_tables.h"
#include "port.h"
#include "sarm_tables.h"
#include "supervisor.h"

typedef struct {
    fa_port_t port;
    const fa_table_t *const *table_list;
    uint32_t table_count;
    fa_table_region_t region;  /* where the tables may live (start NULL: no bound) */
    fa_joint_set_t tables;
    uint32_t n;                /* joints (0 until the tables pass the check) */
    float period_s;
    uint32_t period_us;
    uint32_t end_step;         /* first run step past the table's last row */
    uint32_t t0_steps;         /* run step of the first row: t0 / period */
    const fa_table_t *stream;  /* the streamed table (JOINT_SETPOINT or JOINT_NOMINAL) */
    uint8_t nominal;           /* 1: JOINT_NOMINAL is streamed, else JOINT_SETPOINT */
    float bound[FA_JOINT_MAX]; /* tracking bound per joint (JOINT_LIMITS) */

    fa_supervisor_t sup;
    float q_sent[FA_JOINT_MAX];  /* the set-point last sent per joint (the hold value) */
    uint8_t have_sent;           /* a set-point went out since boot: hold it when stopped */
    uint8_t holding;             /* the last frames carried the hold flag */
    float enc[FA_JOINT_MAX];     /* latest accepted encoder per joint */
    uint8_t enc_seq[FA_JOINT_MAX];
    uint32_t enc_seen, enc_valid, enc_fresh; /* bit masks per joint */

    uint8_t lockstep;
    uint8_t have_control_seq, control_seq;
    uint8_t have_sync;
    uint32_t sync_step;
    uint32_t sensors_missed;

    uint32_t step, run_step;
    uint32_t deadline_misses, deadline_consecutive, deadline_misses_max;
    uint64_t last_step_us, watchdog_us;
    uint32_t watchdog_trips;
    uint32_t rejected_dlc, rejected_id, rejected_stale, rejected_state;
    uint32_t send_failures;
    uint8_t sp_seq, heartbeat_counter;
} fa_sarm_t;

void fa_sarm_init(fa_sarm_t *c, const fa_port_t *port, const fa_table_t *const *tables,
                  uint32_t count, int lockstep);
void fa_sarm_init_in(fa_sarm_t *c, const fa_port_t *port, const fa_table_t *const *tables,
                     uint32_t count, int lockstep, const fa_table_region_t *region);
int fa_sarm_on_frame(fa_sarm_t *c, const fa_frame_t *frame);
uint32_t fa_sarm_poll(fa_sarm_t *c, uint32_t max_frames);
void fa_sarm_step(fa_sarm_t *c, uint64_t release_us);
/* When more than watchdog_us have passed since the last step (or START) while running or done:
 * latches FA_FAULT_WATCHDOG and sends the hold frames and a STATUS at once. 1 when it acted. */
int fa_sarm_watchdog(fa_sarm_t *c, uint64_t now_us);
/* Stream JOINT_NOMINAL (1) or JOINT_SETPOINT (0) from the next arm; in idle only. 1 when applied. */
int fa_sarm_set_nominal(fa_sarm_t *c, int nominal);
/* Orderly shutdown: leave armed/running/done for idle; the hold frames and a STATUS. */
void fa_sarm_halt(fa_sarm_t *c);

/* JOINT_SETPOINT frame of one joint (exposed for the tests): the position saturated to the
 * DBC's [-1000, 1000], NaN sent as 0. */
void fa_sarm_setpoint_frame(fa_frame_t *f, uint32_t joint, float q, int hold, int nominal,
                            uint8_t seq, uint32_t step);

#endif
