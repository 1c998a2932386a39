/* Supervisor: boot -> (tables checked) -> idle -> armed -> running -> done, and fault from
 * every state. Arm, start, stop and mode changes come only from control requests; a fault
 * latches (the first cause is kept) until a clear request, which succeeds only when the caller
 * says the fault's cause is gone. The codes equal the DBC's value tables (checked at compile
 * time in protocol.c). */
#ifndef FLEXARM_SUPERVISOR_H
#define FLEXARM_SUPERVISOR_H

#include "law.h"

typedef enum {
    FA_STATE_BOOT = 0,
    FA_STATE_IDLE = 1,
    FA_STATE_ARMED = 2,
    FA_STATE_RUNNING = 3,
    FA_STATE_DONE = 4,
    FA_STATE_FAULT = 5
} fa_state_t;

typedef enum {
    FA_FAULT_NONE = 0,
    FA_FAULT_TABLE_CRC = 1,      /* a table's CRC-32 does not match its data         */
    FA_FAULT_TABLE_SCHEMA = 2,   /* missing table, magic, schema, shape or contents  */
    FA_FAULT_SENSOR_TIMEOUT = 3, /* no fresh sensor frame for FA_SENSOR_TIMEOUT_STEPS */
    FA_FAULT_SENSOR_RANGE = 4,   /* invalid code or travel beyond state_max[0]       */
    FA_FAULT_DIVERGENCE = 5,     /* tracking error, state or command beyond bounds   */
    FA_FAULT_DEADLINE = 6,       /* too many consecutive deadline misses             */
    FA_FAULT_NONFINITE = 7,      /* NaN or inf in the sensors, state or command      */
    FA_FAULT_WATCHDOG = 8        /* no step for the watchdog bound while driving     */
} fa_fault_t;

typedef enum {
    FA_REQ_NONE = 0,
    FA_REQ_ARM = 1,
    FA_REQ_START = 2,
    FA_REQ_STOP = 3,
    FA_REQ_CLEAR_FAULT = 4,
    FA_REQ_SET_MODE = 5
} fa_request_t;

typedef struct {
    fa_state_t state;
    fa_fault_t fault;
    fa_mode_t mode;
} fa_supervisor_t;

/* Leave boot: idle when the table check found nothing (table_fault == FA_FAULT_NONE),
 * else fault with that cause. */
void fa_sup_boot(fa_supervisor_t *s, fa_fault_t table_fault);

/* Apply a control request. can_arm: a valid sensor sample is at hand; cause_gone: for a clear
 * request, the current fault's cause no longer holds. mode is used by FA_REQ_SET_MODE.
 * Returns 1 when applied, 0 when the request is not allowed now (nothing changes). */
int fa_sup_request(fa_supervisor_t *s, fa_request_t req, uint32_t mode, int can_arm,
                   int cause_gone);

/* Enter fault (from any state); an already latched fault keeps its first cause. */
void fa_sup_fault(fa_supervisor_t *s, fa_fault_t cause);

/* The references have ended: running -> done. */
void fa_sup_finish(fa_supervisor_t *s);

/* States in which the observer runs and sensor faults count. */
int fa_sup_active(const fa_supervisor_t *s);

/* States in which the law drives the motor. */
int fa_sup_driving(const fa_supervisor_t *s);

#endif
