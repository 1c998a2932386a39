/* Boot check of the table set: every table of fa_tables.h present once, with the right magic,
 * schema, format, shape, sample period and config hash (the same for all), its CRC-32 over
 * the stored data, finite values, and a MODEL whose constants make physical sense. A failed
 * check makes the supervisor refuse to arm. Work is linear in the table sizes. */
#ifndef FLEXARM_TABLECHECK_H
#define FLEXARM_TABLECHECK_H

#include "fa_tables.h"
#include "supervisor.h"

#define FA_TABLE_MAX_ROWS (1u << 22) /* bounds the boot work and the CRC length */
#define FA_TABLE_MAX_LIST 16u

/* The checked tables by id (index 0 unused). */
typedef struct {
    const fa_table_t *by_id[FA_TABLE_COUNT + 1];
} fa_table_set_t;

/* Columns each table id must have (0 for an unknown id). */
uint32_t fa_table_expected_cols(uint32_t id);

/* Check count tables in any order; fills set on success. Returns FA_FAULT_NONE,
 * FA_FAULT_TABLE_SCHEMA or FA_FAULT_TABLE_CRC. */
fa_fault_t fa_tables_check(const fa_table_t *const *list, uint32_t count, fa_table_set_t *set);

/* Check the MODEL constants alone (finite, positive where they must be, 1 <= n <= 5). */
int fa_model_is_sane(const fa_model_t *m);

#endif
