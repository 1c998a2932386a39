/* Boot check of the serial arm's joint table set (fa_tables.h, fa_joint_table_id_t): the three
 * joint tables once each; every header and its data inside the port's region; magic, schema,
 * id, format, shape (1..FA_JOINT_MAX joints, one row of limits, rows in bounds) and byte size
 * before any data is read; the CRC-32 over header and data; then one period and one start for
 * all three (within the loop's bounds), the same joints in all (count and unit letters, 'r' or
 * 'm' per joint), Q15 scale, one config hash, finite values, both set-point tables as long as
 * each other, every tracking bound > 0, and no row of either set-point table stepping by more
 * than its joint's bound (a drive could not follow such a jump without the divergence fault).
 * A refused set makes the supervisor refuse to arm; the set records why. Work is linear in the
 * table sizes. */
#ifndef FLEXARM_SARM_TABLES_H
#define FLEXARM_SARM_TABLES_H

#include "fa_tables.h"
#include "supervisor.h"
#include "tablecheck.h"

typedef enum {
    FA_JR_NONE = 0,
    FA_JR_LIST,      /* list NULL, too long, or a NULL entry                         */
    FA_JR_REGION,    /* header or data outside the port's table region              */
    FA_JR_MAGIC,
    FA_JR_SCHEMA,
    FA_JR_ID,        /* not a joint table id (a rack-arm table is one of these)     */
    FA_JR_DUPLICATE,
    FA_JR_MISSING,
    FA_JR_FORMAT,    /* not F32 or Q15                                               */
    FA_JR_SHAPE,     /* joints not 1..8 or not the same in all, rows out of bounds,  */
                     /* LIMITS not one row, NOMINAL not as long as SETPOINT          */
    FA_JR_SIZE,      /* data bytes beyond FA_TABLE_MAX_BYTES                         */
    FA_JR_CRC,
    FA_JR_PERIOD,    /* out of bounds or not the same in all                         */
    FA_JR_T0,        /* out of bounds or not the same in all                         */
    FA_JR_SCALE,     /* Q15 scale not finite positive, or F32 scale not 1            */
    FA_JR_UNITS,     /* not one 'r' or 'm' per joint, not NUL-padded, or not the same */
    FA_JR_HASH,      /* config hashes differ                                         */
    FA_JR_NONFINITE, /* NaN or inf in the data                                       */
    FA_JR_LIMITS,    /* a tracking bound not > 0                                     */
    FA_JR_JUMP,      /* a set-point row steps by more than the joint's bound         */
    FA_JR_COUNT
} fa_joint_reason_t;

/* The checked tables (index id - FA_JOINT_TABLE_FIRST), the joints, and the outcome. */
typedef struct {
    const fa_table_t *by_id[FA_JOINT_TABLE_COUNT];
    uint32_t joints;
    fa_joint_reason_t reason;
    uint32_t reason_id; /* table id the reason is about (0: the list or the set) */
} fa_joint_set_t;

/* Short name of a reason ("crc", "jump", ...). */
const char *fa_joint_reason_name(fa_joint_reason_t r);

/* Value number i of a checked table in SI units, whatever its storage format. */
float fa_joint_value(const fa_table_t *t, uint32_t i);

/* Check count tables in any order; fills set on success, set->reason always. region NULL: no
 * section bound (only FA_TABLE_MAX_BYTES). Returns FA_FAULT_NONE, FA_FAULT_TABLE_SCHEMA or
 * FA_FAULT_TABLE_CRC. */
fa_fault_t fa_joint_tables_check(const fa_table_t *const *list, uint32_t count,
                                 const fa_table_region_t *region, fa_joint_set_t *set);

#endif
