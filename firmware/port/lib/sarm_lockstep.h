/* In-process lockstep port of the serial-arm controller (core/sarm.c), as port/lib/lockstep.h is
 * of the rack arm's: the caller hands in every received frame, asks for one step on a fresh SYNC
 * and reads the frames the step sent. The clock is virtual (one period per step, nothing else),
 * so no step is late and the watchdog is never asked; the tables come from the caller's memory
 * and are checked as every port's. Built into build/firmware/libflexarm-lockstep.so (make -C
 * firmware lib); host/flexarm/sil/lockstep.py loads it (`flexarm sil --bus lockstep` on a dh_arm
 * config). No heap, no OS call. */
#ifndef FLEXARM_LIB_SARM_LOCKSTEP_H
#define FLEXARM_LIB_SARM_LOCKSTEP_H

#include <stddef.h>

#include "sarm.h"

#define FA_SARM_LIB_OUT_MAX 24u /* frames one call sends: a set-point per joint (<= 8), STATUS,
                                   HEARTBEAT, with room to spare */

typedef struct {
    fa_sarm_t ctrl;
    uint64_t clock_us;
    uint32_t nout;    /* frames sent since the last fa_sarm_lib_frame or fa_sarm_lib_step */
    uint32_t dropped; /* frames beyond FA_SARM_LIB_OUT_MAX in one call (never expected) */
    fa_frame_t out[FA_SARM_LIB_OUT_MAX];
} fa_sarm_lib_t;

/* sizeof(fa_sarm_lib_t): the caller allocates (and aligns) the instance. */
size_t fa_sarm_lib_size(void);

/* Boot the controller on `count` tables (lockstep), streaming JOINT_NOMINAL when `nominal`.
 * Returns the joint-set check's reason (0: the set passed). */
int fa_sarm_lib_init(fa_sarm_lib_t *lib, const fa_table_t *const *tables, uint32_t count, int nominal);

/* Name of a joint-set check reason (fa_joint_reason_name). */
const char *fa_sarm_lib_reason_name(int reason);

/* One received frame; 1 for a fresh SYNC ("call fa_sarm_lib_step now"). */
int fa_sarm_lib_frame(fa_sarm_lib_t *lib, uint32_t id, uint32_t dlc, const uint8_t data[8]);

/* One step at the virtual clock; the number of frames it sent (in out). */
uint32_t fa_sarm_lib_step(fa_sarm_lib_t *lib);

/* Frame i of the last call's output (i < nout): id, dlc and 8 data bytes; 0, or -1 past nout. */
int fa_sarm_lib_out(const fa_sarm_lib_t *lib, uint32_t i, uint32_t *id, uint8_t *dlc, uint8_t data[8]);

/* Frames one call could not keep (FA_SARM_LIB_OUT_MAX); 0 in every run so far. */
uint32_t fa_sarm_lib_dropped(const fa_sarm_lib_t *lib);

#endif
