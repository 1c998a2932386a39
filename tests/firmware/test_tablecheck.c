/* Boot check of the table set: a valid set passes, and every kind of damage is caught with
 * the right fault (schema for structure and contents, CRC for anything that changed after the
 * CRC was taken) and the right reason. Each header field is corrupted in turn: as it would be
 * by a flipped bit (the CRC or a structural check catches it before any data is read), and with
 * its CRC taken again, as a host that wrote a wrong value would (the contents checks catch it). */
#include "unity.h"
#include "fixture.h"

static fx_set_t pristine, set;
static fa_table_set_t out;

void setUp(void)
{
    memcpy(&set, &pristine, sizeof set);
    fx_relink(&set);
}

void tearDown(void) {}

static fa_fault_t check(void)
{
    return fa_tables_check(set.list, FA_TABLE_COUNT, NULL, &out);
}

static void recrc_all(void)
{
    for (int i = 0; i < FA_TABLE_COUNT; ++i) fx_recrc(&set, i);
}

/* The check refuses with fault and reason (about table id). */
#define REFUSED(fault, why, id_)                                           \
    do {                                                                  \
        TEST_ASSERT_EQUAL_INT(fault, check());                            \
        TEST_ASSERT_EQUAL_STRING(fa_table_reason_name(why), fa_table_reason_name(out.reason)); \
        TEST_ASSERT_EQUAL_UINT32(id_, out.reason_id);                     \
        TEST_ASSERT_NULL(out.by_id[FA_TABLE_MODEL]);                      \
    } while (0)

static void test_valid_set_passes_in_any_order(void)
{
    const fa_table_t *shuffled[FA_TABLE_COUNT] = {&set.t[4], &set.t[5], &set.t[2], &set.t[0], &set.t[3], &set.t[1]};
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    TEST_ASSERT_EQUAL_INT(FA_TR_NONE, out.reason);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_tables_check(shuffled, FA_TABLE_COUNT, NULL, &out));
    for (uint32_t id = 1; id <= FA_TABLE_COUNT; ++id) TEST_ASSERT_EQUAL_UINT32(id, out.by_id[id]->id);
}

static void test_crc_is_over_header_and_data(void)
{
    /* the core's fa_table_crc agrees with the fixture's own serialisation, and differs from
     * the CRC of the data alone */
    for (int i = 0; i < FA_TABLE_COUNT; ++i) {
        const fa_table_t *t = &set.t[i];
        size_t bytes = (size_t)t->rows * t->cols * (t->format == FA_FORMAT_Q15 ? 2u : 4u);
        TEST_ASSERT_EQUAL_HEX32(t->crc32, fa_table_crc(t, bytes));
        TEST_ASSERT_NOT_EQUAL(t->crc32, fa_crc32(0u, t->data, bytes));
    }
}

static void test_model_is_one_column_only(void)
{
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());  /* FA_MODEL_FLOATS rows, 1 col */
    set.t[4].rows = 1u;                          /* the same values as one row */
    set.t[4].cols = (uint32_t)FA_MODEL_FLOATS;
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SHAPE, FA_TABLE_MODEL);
    set.t[4].rows = 2u;
    set.t[4].cols = 1u;
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SHAPE, FA_TABLE_MODEL);
}

static void test_flipped_data_bit_is_a_crc_fault(void)
{
    for (int i = 0; i < FA_TABLE_COUNT; ++i) {
        uint8_t *bytes = (uint8_t *)(uintptr_t)set.t[i].data;
        bytes[3] ^= 0x10u;
        REFUSED(FA_FAULT_TABLE_CRC, FA_TR_CRC, set.t[i].id);
        bytes[3] ^= 0x10u;
        TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    }
}

/* One flipped bit in each header field of each table, CRC as it was: refused, before any data
 * is read when the field decides where or how much to read. */
static void test_each_header_field_flipped_is_refused(void)
{
    for (int i = 0; i < FA_TABLE_COUNT; ++i) {
        fa_table_t saved = set.t[i];
        fa_table_t *t = &set.t[i];
        uint32_t id = saved.id;
        t->magic ^= 1u;        REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_MAGIC, 0u); *t = saved;
        t->schema ^= 1u;       REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SCHEMA, 0u); *t = saved;
        t->format ^= 4u;       REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_FORMAT, id); *t = saved;
        t->id ^= 8u;           REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_ID, 0u); *t = saved;
        t->cols ^= 2u;         REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SHAPE, id); *t = saved;
        t->rows ^= 1u << 30;   REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SHAPE, id); *t = saved;
        t->period_s *= 0.5f;   REFUSED(FA_FAULT_TABLE_CRC, FA_TR_CRC, id); *t = saved; /* 1e-3 -> 5e-4 */
        t->t0_s = 1e-3f;       REFUSED(FA_FAULT_TABLE_CRC, FA_TR_CRC, id); *t = saved;
        t->scale = -t->scale;  REFUSED(FA_FAULT_TABLE_CRC, FA_TR_CRC, id); *t = saved;
        t->units[0] ^= 0x20;   REFUSED(FA_FAULT_TABLE_CRC, FA_TR_CRC, id); *t = saved;
        t->units[15] = 'x';    REFUSED(FA_FAULT_TABLE_CRC, FA_TR_CRC, id); *t = saved;
        t->crc32 ^= 1u << 17;  REFUSED(FA_FAULT_TABLE_CRC, FA_TR_CRC, id); *t = saved;
        t->config_hash[5] ^= 1u; REFUSED(FA_FAULT_TABLE_CRC, FA_TR_CRC, id); *t = saved;
        t->data = NULL;        REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_REGION, id); *t = saved;
        if (id != FA_TABLE_MODEL) {
            t->rows += 1u;     REFUSED(FA_FAULT_TABLE_CRC, FA_TR_CRC, id); *t = saved;
            t->rows = 0u;      REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SHAPE, id); *t = saved;
        } else {
            t->rows += 1u;     REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SHAPE, id); *t = saved;
        }
        TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    }
}

/* A large rows that still passes the shape bound: refused by size before the CRC loop could
 * read past the table (once up to ~48 MB past Y_REF). */
static void test_rows_beyond_the_byte_bound_are_refused_unread(void)
{
    set.t[2].rows = FA_TABLE_MAX_BYTES / (3u * 4u) + 1u;
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SIZE, FA_TABLE_Y_REF);
    set.t[2].rows = FA_TABLE_MAX_ROWS + 1u;
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SHAPE, FA_TABLE_Y_REF);
    set.t[2].rows = 1u << 22; /* 48 MiB of Y_REF */
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SIZE, FA_TABLE_Y_REF);
}

/* The same fields with a valid CRC (a host that wrote them so): the contents checks. */
static void test_wrong_header_values_with_valid_crc_are_refused(void)
{
    static const float bad_periods[] = {5e-4f, 1e-30f, 1e30f, 0.0f, -1e-3f, NAN, INFINITY};
    static const float bad_t0[] = {-1e-3f, 1e30f, INFINITY, NAN};
    /* period changed in one table alone: the tables disagree */
    for (int i = 0; i < FA_TABLE_COUNT; ++i) {
        if (set.t[i].id == FA_TABLE_Y_REF) continue; /* the reference the others are held to */
        set.t[i].period_s = 5e-4f; fx_recrc(&set, i);
        REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_PERIOD, set.t[i].id);
        setUp();
        set.t[i].t0_s = 0.5e-3f; fx_recrc(&set, i);
        REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_T0, set.t[i].id);
        setUp();
    }
    /* every header's period the same but the MODEL discretised at 1 ms: model period */
    for (int i = 0; i < FA_TABLE_COUNT; ++i) set.t[i].period_s = 5e-4f;
    recrc_all();
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_MODEL_PERIOD, FA_TABLE_MODEL);
    /* ... and with the model agreeing, a bad period is out of bounds (no UB cast in fa_init) */
    for (unsigned k = 0; k < sizeof bad_periods / sizeof bad_periods[0]; ++k) {
        setUp();
        for (int i = 0; i < FA_TABLE_COUNT; ++i) set.t[i].period_s = bad_periods[k];
        set.model.period_s = bad_periods[k];
        recrc_all();
        if (k == 0) {
            TEST_ASSERT_EQUAL(FA_FAULT_NONE, check()); /* 0.5 ms agreed everywhere: fine */
            continue;
        }
        REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_PERIOD, FA_TABLE_U_FF);
    }
    for (unsigned k = 0; k < sizeof bad_t0 / sizeof bad_t0[0]; ++k) {
        setUp();
        for (int i = 0; i < FA_TABLE_COUNT; ++i) set.t[i].t0_s = bad_t0[k];
        recrc_all();
        REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_T0, FA_TABLE_U_FF);
    }
    setUp(); /* a common start later than 0 is fine while the steps stay float-exact */
    for (int i = 0; i < FA_TABLE_COUNT; ++i) set.t[i].t0_s = 0.25f;
    recrc_all();
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    setUp();
    set.t[1].scale = 2.0f; fx_recrc(&set, 1);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SCALE, FA_TABLE_W_B_REF);
    setUp();
    strcpy(set.t[0].units, "mV"); fx_recrc(&set, 0);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_UNITS, FA_TABLE_U_FF);
    setUp();
    set.t[2].units[14] = 'x'; fx_recrc(&set, 2); /* after the NUL: not padded */
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_UNITS, FA_TABLE_Y_REF);
    setUp();
    strcpy(set.t[3].units, "m,m"); fx_recrc(&set, 3);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_UNITS, FA_TABLE_CORRECTION);
    setUp();
    set.t[3].config_hash[7] ^= 1u; fx_recrc(&set, 3);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_HASH, FA_TABLE_CORRECTION);
    setUp();
    set.t[1].id = FA_TABLE_U_FF; fx_recrc(&set, 1);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_DUPLICATE, FA_TABLE_U_FF);
    setUp();
    set.t[4].format = FA_FORMAT_Q15; fx_recrc(&set, 4);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_FORMAT, FA_TABLE_MODEL);
}

static void test_region_bounds_headers_and_data(void)
{
    fa_table_region_t all = {&set, (const char *)&set + sizeof set};
    fa_table_region_t late_start = {(const char *)set.t[0].data + 4u, all.end};
    fa_table_region_t headers_only = {&set.t[0], &set.t[FA_TABLE_COUNT]};
    fa_table_region_t elsewhere = {&pristine, (const char *)&pristine + sizeof pristine};
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_tables_check(set.list, FA_TABLE_COUNT, &all, &out));
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(set.list, FA_TABLE_COUNT, &elsewhere, &out));
    TEST_ASSERT_EQUAL_INT(FA_TR_REGION, out.reason);
    TEST_ASSERT_EQUAL_UINT32(0u, out.reason_id); /* the header itself: its id is not read */
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(set.list, FA_TABLE_COUNT, &headers_only, &out));
    TEST_ASSERT_EQUAL_INT(FA_TR_REGION, out.reason);
    TEST_ASSERT_EQUAL_UINT32(FA_TABLE_U_FF, out.reason_id);
    /* the first value of U_FF lies before the region's start */
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(set.list, FA_TABLE_COUNT, &late_start, &out));
    TEST_ASSERT_EQUAL_INT(FA_TR_REGION, out.reason);
    TEST_ASSERT_EQUAL_UINT32(FA_TABLE_U_FF, out.reason_id);
    /* rows that run the data past the region (though within the byte bound) */
    set.t[3].rows = (uint32_t)(((uintptr_t)all.end - (uintptr_t)set.t[3].data) / 4u) + 1u;
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(set.list, FA_TABLE_COUNT, &all, &out));
    TEST_ASSERT_EQUAL_INT(FA_TR_REGION, out.reason);
    TEST_ASSERT_EQUAL_UINT32(FA_TABLE_CORRECTION, out.reason_id);
}

static void test_q15_needs_a_positive_scale(void)
{
    fx_params_t p = set.p;
    p.q15_uff = 8.0f;
    fx_build(&set, &p);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    set.t[0].scale = 0.0f;
    fx_recrc(&set, 0);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SCALE, FA_TABLE_U_FF);
    set.t[0].scale = NAN;
    fx_recrc(&set, 0);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SCALE, FA_TABLE_U_FF);
}

static void test_missing_duplicate_or_null_tables(void)
{
    const fa_table_t *dup[FA_TABLE_COUNT] = {&set.t[0], &set.t[0], &set.t[2], &set.t[3], &set.t[4], &set.t[5]};
    const fa_table_t *holes[FA_TABLE_COUNT] = {&set.t[0], NULL, &set.t[2], &set.t[3], &set.t[4], &set.t[5]};
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(set.list, FA_TABLE_COUNT - 1u, NULL, &out));
    TEST_ASSERT_EQUAL_INT(FA_TR_MISSING, out.reason);
    TEST_ASSERT_EQUAL_UINT32(FA_TABLE_IDENT, out.reason_id);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(dup, FA_TABLE_COUNT, NULL, &out));
    TEST_ASSERT_EQUAL_INT(FA_TR_DUPLICATE, out.reason);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(holes, FA_TABLE_COUNT, NULL, &out));
    TEST_ASSERT_EQUAL_INT(FA_TR_LIST, out.reason);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(NULL, 0u, NULL, &out));
    TEST_ASSERT_EQUAL_INT(FA_TR_LIST, out.reason);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(set.list, FA_TABLE_MAX_LIST + 1u, NULL, &out));
    TEST_ASSERT_EQUAL_INT(FA_TR_LIST, out.reason);
}

static void test_nonfinite_data_with_valid_crc_is_a_schema_fault(void)
{
    set.yref[5] = NAN;
    fx_recrc(&set, 2);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_NONFINITE, FA_TABLE_Y_REF);
}

/* Each nonsensical model constant, with its CRC made valid again, is refused. */
static void test_insane_model_is_a_schema_fault(void)
{
    fa_model_t good = set.model;
    float *fields[] = {&set.model.R, &set.model.K_tau, &set.model.K_b, &set.model.r1,
                       &set.model.supply_V, &set.model.slew_V_per_s, &set.model.y_err_max,
                       &set.model.encoder_m_per_count, &set.model.strain_per_unit,
                       &set.model.state_max[3], &set.model.by};
    for (unsigned i = 0; i < sizeof fields / sizeof fields[0]; ++i) {
        *fields[i] = 0.0f;
        fx_recrc(&set, 4);
        REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_MODEL, FA_TABLE_MODEL);
        set.model = good;
    }
    set.model.n = 0.0f;  fx_recrc(&set, 4); REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_MODEL, FA_TABLE_MODEL); set.model = good;
    set.model.n = 6.0f;  fx_recrc(&set, 4); REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_MODEL, FA_TABLE_MODEL); set.model = good;
    set.model.n = 1.5f;  fx_recrc(&set, 4); REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_MODEL, FA_TABLE_MODEL); set.model = good;
    set.model.Kp = -1.0f; fx_recrc(&set, 4); REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_MODEL, FA_TABLE_MODEL); set.model = good;
    set.model.A[7] = INFINITY; fx_recrc(&set, 4); REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_NONFINITE, FA_TABLE_MODEL); set.model = good;
    set.model.period_s = 2e-3f; fx_recrc(&set, 4); REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_MODEL_PERIOD, FA_TABLE_MODEL); set.model = good;
    fx_recrc(&set, 4);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
}

/* A supply the COMMAND signal cannot carry (48 V: 40 V would go out as -25.535 V) is refused;
 * the range's end itself is fine. */
static void test_supply_above_the_command_range_is_refused(void)
{
    set.model.supply_V = 48.0f;
    fx_recrc(&set, 4);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SUPPLY, FA_TABLE_MODEL);
    set.model.supply_V = nextafterf(FA_COMMAND_VOLTS_MAX, 100.0f);
    fx_recrc(&set, 4);
    REFUSED(FA_FAULT_TABLE_SCHEMA, FA_TR_SUPPLY, FA_TABLE_MODEL);
    set.model.supply_V = FA_COMMAND_VOLTS_MAX;
    fx_recrc(&set, 4);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
}

static void test_expected_columns_units_and_names(void)
{
    TEST_ASSERT_EQUAL_UINT32(3u, fa_table_expected_cols(FA_TABLE_Y_REF));
    TEST_ASSERT_EQUAL_UINT32(1u, fa_table_expected_cols(FA_TABLE_CORRECTION));
    TEST_ASSERT_EQUAL_UINT32(1u, fa_table_expected_cols(FA_TABLE_MODEL));
    TEST_ASSERT_EQUAL_UINT32(0u, fa_table_expected_cols(0u));
    TEST_ASSERT_EQUAL_UINT32(0u, fa_table_expected_cols(FA_TABLE_COUNT + 1u));
    TEST_ASSERT_EQUAL_STRING("m,m/s,m/s^2", fa_table_expected_units(FA_TABLE_Y_REF));
    TEST_ASSERT_NULL(fa_table_expected_units(0u));
    TEST_ASSERT_EQUAL_STRING("crc", fa_table_reason_name(FA_TR_CRC));
    TEST_ASSERT_EQUAL_STRING("supply", fa_table_reason_name(FA_TR_SUPPLY));
    TEST_ASSERT_EQUAL_STRING("?", fa_table_reason_name(FA_TR_COUNT));
}

int main(void)
{
    fx_params_t p;
    fx_default_params(&p);
    p.t_end = 0.2;
    fx_build(&pristine, &p);
    UNITY_BEGIN();
    RUN_TEST(test_valid_set_passes_in_any_order);
    RUN_TEST(test_crc_is_over_header_and_data);
    RUN_TEST(test_model_is_one_column_only);
    RUN_TEST(test_flipped_data_bit_is_a_crc_fault);
    RUN_TEST(test_each_header_field_flipped_is_refused);
    RUN_TEST(test_rows_beyond_the_byte_bound_are_refused_unread);
    RUN_TEST(test_wrong_header_values_with_valid_crc_are_refused);
    RUN_TEST(test_region_bounds_headers_and_data);
    RUN_TEST(test_q15_needs_a_positive_scale);
    RUN_TEST(test_missing_duplicate_or_null_tables);
    RUN_TEST(test_nonfinite_data_with_valid_crc_is_a_schema_fault);
    RUN_TEST(test_insane_model_is_a_schema_fault);
    RUN_TEST(test_supply_above_the_command_range_is_refused);
    RUN_TEST(test_expected_columns_units_and_names);
    return UNITY_END();
}
