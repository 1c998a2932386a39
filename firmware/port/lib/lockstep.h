/* In-process lockstep port of the firmware core, for host tools (flexarm.sil.lockstep loads it
 * with ctypes as build/firmware/libflexarm-lockstep.so): the caller hands in every received
 * frame, asks for one step and reads the frames the step sent. The port clock is virtual: it
 * advances by one period per step and by nothing else, so no step is ever late, the watchdog
 * never trips, and a run is a pure function of the frames in (one step per fresh SYNC, as the
 * Linux port's --lockstep). The tables come from the caller's memory (any fa_table_t list, as
 * the host's codegen encodes them); the core checks them like every port. No heap, no OS call. */
#ifndef FLEXARM_LIB_LOCKSTEP_H
#define FLEXARM_LIB_LOCKSTEP_H

#include <stddef.h>

#include "controller.h"

#define FA_LIB_OUT_MAX 8u /* frames one step sends: COMMAND, STATUS, HEARTBEAT */

typedef struct {
    fa_ctrl_t ctrl;
    uint64_t clock_us;
    uint32_t nout;    /* frames sent since the last fa_lib_frame or fa_lib_step */
    uint32_t dropped; /* frames beyond FA_LIB_OUT_MAX in one call (never expected) */
    fa_frame_t out[FA_LIB_OUT_MAX];
} fa_lib_t;

/* sizeof(fa_lib_t): the caller allocates (and aligns) the instance. */
size_t fa_lib_size(void);

/* Boot the core on `count` tables (lockstep). Returns the table check's reason (FA_TR_NONE: ok). */
int fa_lib_init(fa_lib_t *lib, const fa_table_t *const *tables, uint32_t count);

/* Name of a table-check reason (fa_table_reason_name). */
const char *fa_lib_reason_name(int reason);

/* One received frame (id with the port.h flags, dlc, 8 data bytes). Returns 1 for a fresh SYNC:
 * "call fa_lib_step now". Frames the core sends in answer (none today) are kept in out. */
int fa_lib_frame(fa_lib_t *lib, uint32_t id, uint32_t dlc, const uint8_t data[8]);

/* One control step at the virtual clock; returns the number of frames it sent (in out). */
uint32_t fa_lib_step(fa_lib_t *lib);

/* Frame i of the last call's output (i < nout): id, dlc and 8 data bytes; 0, or -1 past nout. */
int fa_lib_out(const fa_lib_t *lib, uint32_t i, uint32_t *id, uint8_t *dlc, uint8_t data[8]);

/* State, mode, fault and the run step, for the caller's log. */
void fa_lib_status(const fa_lib_t *lib, uint32_t out[4]);

#endif
