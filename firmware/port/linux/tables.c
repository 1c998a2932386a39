#include "tables.h"

#include "fixture.h"

#ifdef FA_HAVE_HOST_TABLES
#include "fa_tables_index.h"
#endif

static fx_set_t fixture_set;

int fa_linux_have_host_tables(void)
{
#ifdef FA_HAVE_HOST_TABLES
    return 1;
#else
    return 0;
#endif
}

const fa_table_t *const *fa_linux_tables(int fixture, uint32_t *count)
{
    *count = FA_TABLE_COUNT;
    if (fixture) {
        fx_params_t p;
        fx_default_params(&p);
        p.modes = 2;
        fx_build(&fixture_set, &p);
        return fixture_set.list;
    }
#ifdef FA_HAVE_HOST_TABLES
    return fa_tables;
#else
    return NULL;
#endif
}
