/* Boot check of the table set: a valid set passes, and every kind of damage is caught with
 * the right fault (schema for structure and contents, CRC for data that changed). */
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
    return fa_tables_check(set.list, FA_TABLE_COUNT, &out);
}

static void test_valid_set_passes_in_any_order(void)
{
    const fa_table_t *shuffled[FA_TABLE_COUNT] = {&set.t[4], &set.t[2], &set.t[0], &set.t[3], &set.t[1]};
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_tables_check(shuffled, FA_TABLE_COUNT, &out));
    for (uint32_t id = 1; id <= FA_TABLE_COUNT; ++id) TEST_ASSERT_EQUAL_UINT32(id, out.by_id[id]->id);
}

static void test_model_is_one_column_only(void)
{
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());  /* FA_MODEL_FLOATS rows, 1 col */
    set.t[4].rows = 1u;                          /* the same values as one row */
    set.t[4].cols = (uint32_t)FA_MODEL_FLOATS;
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check());
    set.t[4].rows = 2u;
    set.t[4].cols = 1u;
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check());
}

static void test_flipped_data_bit_is_a_crc_fault(void)
{
    for (int i = 0; i < FA_TABLE_COUNT; ++i) {
        uint8_t *bytes = (uint8_t *)(uintptr_t)set.t[i].data;
        bytes[3] ^= 0x10u;
        TEST_ASSERT_EQUAL(FA_FAULT_TABLE_CRC, check());
        bytes[3] ^= 0x10u;
        TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    }
}

static void test_wrong_stored_crc_is_a_crc_fault(void)
{
    set.t[2].crc32 ^= 1u;
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_CRC, check());
}

static void test_header_damage_is_a_schema_fault(void)
{
    fa_table_t saved = set.t[2];
    fa_table_t *t = &set.t[2];
    t->magic ^= 1u;                TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->schema = FA_TABLE_SCHEMA + 1u; TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->format = 7u;                TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->cols = 1u;                  TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->rows = 0u;                  TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->rows = FA_TABLE_MAX_ROWS + 1u; TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->period_s = 0.0f;            TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->period_s = NAN;             TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->t0_s = INFINITY;            TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->data = NULL;                TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->id = 9u;                    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    t->config_hash[7] ^= 1u;       TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); *t = saved;
    set.t[4].format = FA_FORMAT_Q15; TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check());
    set.t[4].format = FA_FORMAT_F32;
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
}

static void test_q15_needs_a_positive_scale(void)
{
    fx_params_t p = set.p;
    p.q15_uff = 8.0f;
    fx_build(&set, &p);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    set.t[0].scale = 0.0f;
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check());
}

static void test_missing_duplicate_or_null_tables(void)
{
    const fa_table_t *dup[FA_TABLE_COUNT] = {&set.t[0], &set.t[0], &set.t[2], &set.t[3], &set.t[4]};
    const fa_table_t *holes[FA_TABLE_COUNT] = {&set.t[0], NULL, &set.t[2], &set.t[3], &set.t[4]};
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(set.list, FA_TABLE_COUNT - 1u, &out));
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(dup, FA_TABLE_COUNT, &out));
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(holes, FA_TABLE_COUNT, &out));
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(NULL, 0u, &out));
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_tables_check(set.list, FA_TABLE_MAX_LIST + 1u, &out));
}

static void test_nonfinite_data_with_valid_crc_is_a_schema_fault(void)
{
    set.yref[5] = NAN;
    fx_recrc(&set, 2);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check());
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
        TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check());
        set.model = good;
    }
    set.model.n = 0.0f;  fx_recrc(&set, 4); TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); set.model = good;
    set.model.n = 6.0f;  fx_recrc(&set, 4); TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); set.model = good;
    set.model.n = 1.5f;  fx_recrc(&set, 4); TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); set.model = good;
    set.model.Kp = -1.0f; fx_recrc(&set, 4); TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); set.model = good;
    set.model.A[7] = INFINITY; fx_recrc(&set, 4); TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, check()); set.model = good;
    fx_recrc(&set, 4);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
}

static void test_expected_columns(void)
{
    TEST_ASSERT_EQUAL_UINT32(3u, fa_table_expected_cols(FA_TABLE_Y_REF));
    TEST_ASSERT_EQUAL_UINT32(1u, fa_table_expected_cols(FA_TABLE_CORRECTION));
    TEST_ASSERT_EQUAL_UINT32(1u, fa_table_expected_cols(FA_TABLE_MODEL));
    TEST_ASSERT_EQUAL_UINT32(0u, fa_table_expected_cols(0u));
    TEST_ASSERT_EQUAL_UINT32(0u, fa_table_expected_cols(FA_TABLE_COUNT + 1u));
}

int main(void)
{
    fx_params_t p;
    fx_default_params(&p);
    p.t_end = 0.2;
    fx_build(&pristine, &p);
    UNITY_BEGIN();
    RUN_TEST(test_valid_set_passes_in_any_order);
    RUN_TEST(test_model_is_one_column_only);
    RUN_TEST(test_flipped_data_bit_is_a_crc_fault);
    RUN_TEST(test_wrong_stored_crc_is_a_crc_fault);
    RUN_TEST(test_header_damage_is_a_schema_fault);
    RUN_TEST(test_q15_needs_a_positive_scale);
    RUN_TEST(test_missing_duplicate_or_null_tables);
    RUN_TEST(test_nonfinite_data_with_valid_crc_is_a_schema_fault);
    RUN_TEST(test_insane_model_is_a_schema_fault);
    RUN_TEST(test_expected_columns);
    return UNITY_END();
}
