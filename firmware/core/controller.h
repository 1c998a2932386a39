/* The firmware controller: the whole state in one struct, passed first to every call.
 *
 *   fa_init(c, port, tables, n)   check the tables, boot into idle (or fault)
 *   fa_on_frame(c, frame)         feed one received frame (untrusted); returns 1 for a fresh
 *                                 SYNC in lockstep, i.e. "run fa_step now"
 *   fa_poll(c, max)               receive up to max frames from the port through fa_on_frame
 *   fa_step(c, release_us)        one fixed control step, released at release_us (port clock):
 *                                 sensors -> streamer -> observer -> law (or the IDENT
 *                                 excitation and hold) -> drive -> COMMAND, STATUS (every
 *                                 step) and HEARTBEAT (every 100 steps)
 *   fa_watchdog(c, now_us)        outside the step, from the port clock (timer, main loop):
 *                                 faults and commands 0 V when no step has run for the bound
 *
 * Work per call is bounded: fa_step is O((2n)^2) with n <= 5, fa_poll O(max). */
#ifndef FLEXARM_CONTROLLER_H
#define FLEXARM_CONTROLLER_H

#include "drive.h"
#include "fa_tables.h"
#include "ident.h"
#include "law.h"
#include "observer.h"
#include "port.h"
#include "protocol.h"
#include "streamer.h"
#include "supervisor.h"
#include "tablecheck.h"

#define FA_SENSOR_TIMEOUT_STEPS   5u   /* consecutive steps without a fresh sensor frame      */
#define FA_DEADLINE_MISSES_MAX    3u   /* consecutive deadline misses tolerated               */
#define FA_COMMAND_BOUND_FACTOR   2.0f /* |requested volts| > factor * supply_V is divergent  */
#define FA_COMMAND_BOUND_STEPS    20u  /* ... when it lasts this many consecutive steps        */
#define FA_HEARTBEAT_STEPS        100u
/* Lockstep: a SYNC more than this many steps ahead of the last accepted one is stale (counted
 * in rejected_stale, no step) while the observer runs (armed, running, done); in idle, boot and
 * fault any newer SYNC is accepted (it re-anchors the count, nothing is driven). */
#define FA_SYNC_MAX_AHEAD         8u
/* Watchdog bound: watchdog_us = this many periods after fa_init (the port may change it). */
#define FA_WATCHDOG_PERIODS       10u

typedef struct {
    fa_port_t port;
    const fa_table_t *const *table_list;
    uint32_t table_count;
    fa_table_region_t region;  /* where the tables may live (start NULL: no bound)      */
    fa_table_set_t tables;
    const fa_model_t *model;   /* NULL until the tables pass the check */
    uint32_t n;                /* generalized coordinates of the model */
    float period_s;            /* loop period = Y_REF sample period     */
    uint32_t period_us;
    uint32_t end_step;         /* first run step past every table's end */
    fa_stream_t s_uff, s_yref, s_corr;
    fa_ident_t ident;          /* IDENT mode: excitation, ramp, end of its schedule */
    float x_start;             /* encoder travel at the start request (m) */

    fa_supervisor_t sup;
    fa_observer_t obs;
    fa_drive_t drive;
    fa_ref_t ref;              /* references of the last driving step */
    float volts;               /* last commanded armature voltage       */
    float round_carry;         /* FF: rounding error carried to the next COMMAND (V) */
    float w[FA_MODEL_LOADS];   /* latest tip loads (N, N m)             */
    float z[FA_MODEL_SENSORS]; /* latest encoder travel (m), root strain */

    uint8_t lockstep;          /* 1: steps are triggered by SYNC frames  */
    uint8_t have_sensors;      /* a valid sensor sample has arrived      */
    uint8_t sensors_fresh;     /* ... since the last step                */
    uint8_t sensors_seen;      /* a SENSORS frame has been accepted      */
    uint8_t sensor_seq;        /* last accepted sequence counters        */
    uint8_t have_control_seq, control_seq;
    uint8_t have_sync;
    uint32_t sync_step;
    uint32_t sensors_missed;   /* consecutive steps without fresh sensors */

    uint32_t step;             /* steps since boot                        */
    uint32_t run_step;         /* steps since start                       */
    uint32_t deadline_misses, deadline_consecutive;
    uint32_t deadline_misses_max; /* consecutive misses tolerated (FA_DEADLINE_MISSES_MAX;
                                     the port may change it after fa_init, 0: never fault) */
    uint32_t command_over_bound;
    uint64_t last_step_us;     /* port clock at the end of the last step, or at start     */
    uint64_t watchdog_us;      /* no step for longer than this while running/done: fault */
    float volts_sent;          /* armature voltage of the last COMMAND frame sent        */
    uint32_t watchdog_trips;   /* times fa_watchdog acted                                */
    uint32_t rejected_dlc, rejected_id, rejected_stale, rejected_state;
    uint32_t send_failures;    /* frames port.send refused (COMMAND, STATUS, HEARTBEAT) */
    uint8_t command_seq, heartbeat_counter;
} fa_ctrl_t;

/* Bind the port and the tables (any order; the list must outlive c), check them and boot.
 * lockstep selects SYNC-triggered steps (SYNC frames are otherwise rejected as wrong state).
 * The reason of a refused table set is in c->tables.reason / reason_id. */
void fa_init(fa_ctrl_t *c, const fa_port_t *port, const fa_table_t *const *tables,
             uint32_t count, int lockstep);

/* The same, with every table header and its data required to lie in region (a target's table
 * section; NULL: no bound but FA_TABLE_MAX_BYTES). */
void fa_init_in(fa_ctrl_t *c, const fa_port_t *port, const fa_table_t *const *tables,
                uint32_t count, int lockstep, const fa_table_region_t *region);

int fa_on_frame(fa_ctrl_t *c, const fa_frame_t *frame);

/* Returns the number of fresh SYNC frames seen (lockstep: steps the caller owes). */
uint32_t fa_poll(fa_ctrl_t *c, uint32_t max_frames);

void fa_step(fa_ctrl_t *c, uint64_t release_us);

/* Watchdog, called outside fa_step from the port clock (a timer, or the main loop before each
 * step), never concurrently with the other calls. When more than watchdog_us have passed
 * since the end of the last step (or the start request): in running or done it latches
 * FA_FAULT_WATCHDOG; if that fault is new or the last COMMAND sent was not 0 V, it sends a
 * 0 V COMMAND and a STATUS at once. Returns 1 when it acted, else 0. O(1). */
int fa_watchdog(fa_ctrl_t *c, uint64_t now_us);

/* Choose the law mode locally (port start-up option); allowed in idle and armed only.
 * Returns 1 when applied. */
int fa_set_mode(fa_ctrl_t *c, fa_mode_t mode);

/* Orderly shutdown of the port: leave armed/running/done for idle, send a 0 V COMMAND and a
 * STATUS. A latched fault stays latched. */
void fa_halt(fa_ctrl_t *c);

#endif
