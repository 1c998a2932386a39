/* fa_lockstep_run: one whole lockstep run in one call, the firmware core (firmware/core,
 * compiled as it is) against the C plant stepper (plant_step.h), in this process. Host tooling
 * beside the firmware, built as build/firmware/libflexarm-robust.so (make -C firmware robust-lib)
 * and called through ctypes by host/flexarm/robust/runner.py: the Monte Carlo campaign of
 * `flexarm robust` runs thousands of truth arms, where a frame per ctypes call or a VM boot per
 * arm would cost more than the run.
 *
 * Between the two go the DBC's frames, packed and unpacked by the codec cantools generates from
 * firmware/protocol/flexarm.dbc, in the order the SIL harness sends them (harness._handshake,
 * _run_lockstep; plant_node.c): a still step (SENSORS, SYNC) into idle, SET_MODE, the plant's
 * readings started again (SilArm.reset: the plant has not moved), a still step, ARM, then START
 * and one plant step per SYNC until the task's last step, or a fault and `after_fault` steps
 * more. The core's clock is virtual (one period per step): no step is ever late.
 *
 * The plan is the C plant node's (host/flexarm/sil/fast_node.py write_plan: the SENSORS limits,
 * scales and invalid codes of the DBC, then the plant's plan), written with the node's counters
 * at 0 from a fresh plant. Per run step k (0 = the START step) the outputs hold the plant's true
 * tip, lambda-output point and base before the step, the volts of the step's COMMAND (held by
 * the plant) and the firmware's state from its STATUS. */
#ifndef FLEXARM_SIL_LOCKSTEP_RUN_H
#define FLEXARM_SIL_LOCKSTEP_RUN_H

#include <stddef.h>
#include <stdint.h>

#include "fa_tables.h"

/* Return codes of fa_lockstep_run. */
enum {
    FA_RUN_OK = 0,
    FA_RUN_TABLES = 1,   /* the core refused the tables (info[3]: the check's reason) */
    FA_RUN_PLAN = 2,     /* not a plan (why says what) */
    FA_RUN_MODE = 3,     /* the core did not take the mode */
    FA_RUN_ARM = 4,      /* ARM did not leave the core armed */
    FA_RUN_START = 5,    /* START did not leave it running (or done, or in a fault) */
    FA_RUN_NOISE = 6,    /* the plan's pre-drawn sensor noise ran out */
    FA_RUN_ROWS = 7,     /* the run needs more than cap rows */
    FA_RUN_MEMORY = 8
};

/* mode: the CONTROL frame's control_mode choice (FEEDFORWARD 1, LOOP 2, BOTH 3).
 * tip, y, base, volts: cap doubles each; state: cap bytes.
 * info (4 x int32): rows written, the fault code of the first FAULT state (0: none), its run
 * step (-1: none), and on FA_RUN_TABLES the table check's reason. *why: a static message. */
int fa_lockstep_run(const fa_table_t *const *tables, uint32_t count, const void *plan, size_t len,
                    uint32_t mode, uint32_t steps, uint32_t after_fault, uint32_t cap, double *tip,
                    double *y, double *base, double *volts, uint8_t *state, int32_t info[4],
                    const char **why);

#endif
