/* Table sets the Linux binary can run on: the host's tables/ (linked when the codegen has
 * written them) or the test set of tests/firmware/fixture.h (N = 2 modes), built at start-up. */
#ifndef FLEXARM_LINUX_TABLES_H
#define FLEXARM_LINUX_TABLES_H

#include "fa_tables.h"

/* 1 when tables/ was linked in. */
int fa_linux_have_host_tables(void);

/* The chosen set; NULL when host tables are asked for but not linked in. */
const fa_table_t *const *fa_linux_tables(int fixture, uint32_t *count);

#endif
