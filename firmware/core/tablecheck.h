/* Boot check of the table set. Every table of fa_tables.h present once; each header and its
 * data inside the region the port names (the linker section on a target); magic, schema,
 * format, id, shape and byte size within bounds before any data is read; the CRC-32 over header
 * and data; then one sample period and one start time for all tables, each within bounds, the
 * units of each id, Q15 scale, config hash (the same for all), finite values, and a MODEL
 * whose constants make physical sense, that was discretised at the tables' period and whose
 * supply fits the COMMAND signal (FA_COMMAND_VOLTS_MAX, protocol.h), and an IDENT schedule
 * (ident.h) that ends within FA_RUN_STEPS_MAX steps with an excitation within the supply. A
 * failed check makes the supervisor refuse to arm; the set
 * records why (reason, table id). Work is linear in the table sizes. */
#ifndef FLEXARM_TABLECHECK_H
#define FLEXARM_TABLECHECK_H

#include <stddef.h>

#include "fa_tables.h"
#include "supervisor.h"

#define FA_TABLE_MAX_LIST 16u
/* Loop period bounds (s): 10 us .. 100 ms (100 kHz .. 10 Hz). period_us and every step count
 * derived from them fit 32 bits, and the Cortex-M4 port's SysTick reload fits 24 bits. */
#define FA_PERIOD_MIN_S 1e-5f
#define FA_PERIOD_MAX_S 0.1f
/* A run step's time is (float)run_step * period: step numbers up to the tables' end must be
 * exact in float32, so t0 / period + rows <= 2^24 (rows alone too). */
#define FA_RUN_STEPS_MAX (1u << 24)
#define FA_TABLE_MAX_ROWS FA_RUN_STEPS_MAX
/* Bytes of one table's data on ports that name no region (host, Linux: the tables are in the
 * executable, not in a section of known size): 4 MiB, e.g. 349525 rows of Y_REF, 5.8 min at
 * 1 kHz. A target also bounds header and data by its linker section (fa_table_region_t). */
#ifndef FA_TABLE_MAX_BYTES
#define FA_TABLE_MAX_BYTES (4u << 20)
#endif
/* Why a table set was refused (first problem found; FA_TR_NONE when it passed). */
typedef enum {
    FA_TR_NONE = 0,
    FA_TR_LIST,        /* list NULL, too long, or a NULL entry                      */
    FA_TR_REGION,      /* header or data outside the port's table region           */
    FA_TR_MAGIC,
    FA_TR_SCHEMA,
    FA_TR_ID,          /* unknown id                                               */
    FA_TR_DUPLICATE,   /* the same id twice                                        */
    FA_TR_MISSING,     /* an id missing                                            */
    FA_TR_FORMAT,      /* unknown format, or not F32 for MODEL                     */
    FA_TR_SHAPE,       /* rows / cols wrong for the id, or rows out of bounds      */
    FA_TR_SIZE,        /* data bytes beyond FA_TABLE_MAX_BYTES                     */
    FA_TR_CRC,         /* CRC-32 of header and data does not match                 */
    FA_TR_PERIOD,      /* period out of bounds or not the same in every table      */
    FA_TR_T0,          /* start time out of bounds or not the same in every table  */
    FA_TR_SCALE,       /* Q15 scale not finite positive, or F32 scale not 1        */
    FA_TR_UNITS,       /* units not those of the id, or not NUL-padded             */
    FA_TR_HASH,        /* config hashes differ                                     */
    FA_TR_NONFINITE,   /* NaN or inf in the data                                   */
    FA_TR_MODEL,       /* MODEL constants insane (fa_model_is_sane)                */
    FA_TR_MODEL_PERIOD,/* MODEL discretised at another period                      */
    FA_TR_SUPPLY,      /* MODEL supply above the COMMAND range                     */
    FA_TR_IDENT,       /* IDENT schedule beyond FA_RUN_STEPS_MAX, or an excitation
                          value beyond the supply                                  */
    FA_TR_COUNT
} fa_table_reason_t;

/* Where the tables may live: [start, end) of the port's table section. */
typedef struct {
    const void *start;
    const void *end;
} fa_table_region_t;

/* The checked tables by id (index 0 unused), and the outcome. */
typedef struct {
    const fa_table_t *by_id[FA_TABLE_COUNT + 1];
    fa_table_reason_t reason;
    uint32_t reason_id;  /* table id the reason is about (0: the list or the set) */
} fa_table_set_t;

/* Columns each table id must have (0 for an unknown id). */
uint32_t fa_table_expected_cols(uint32_t id);

/* Units string each table id must carry (NULL for an unknown id). */
const char *fa_table_expected_units(uint32_t id);

/* Short name of a reason ("crc", "period", ...). */
const char *fa_table_reason_name(fa_table_reason_t r);

/* CRC-32 of a table as fa_tables.h defines it (header fields, then data_bytes of data). */
uint32_t fa_table_crc(const fa_table_t *t, size_t data_bytes);

/* Check count tables in any order; fills set on success, set->reason always. region NULL:
 * no section bound (only FA_TABLE_MAX_BYTES). Returns FA_FAULT_NONE, FA_FAULT_TABLE_SCHEMA or
 * FA_FAULT_TABLE_CRC. */
fa_fault_t fa_tables_check(const fa_table_t *const *list, uint32_t count,
                           const fa_table_region_t *region, fa_table_set_t *set);

/* Check the MODEL constants alone (finite, positive where they must be, 1 <= n <= 5, IDENT
 * gains >= 0, an integer number of periods, a ramp peak within the supply). */
int fa_model_is_sane(const fa_model_t *m);

#endif
