/* The generated tables (tables/, flexarm tables) against the contract fa_tables.h, as the
 * firmware sees them: header fields, shapes, units and the CRC-32 of every table's header and
 * data recomputed with fa_crc32 (serialised here, apart from the core's fa_table_crc). Runs on the host and on the Cortex-M4 (QEMU), where it also checks
 * that the directory fa_tables[] sits at the start of section .fa_tables.
 *
 * The committed tables are compiled into this file (#include of their .c, found relative to
 * this file), so the core's generic test rules build it in every variant without extra flags. */
#include "unity.h"
#include "crc32.h"
#include "fa_tables.h"

#include "../../tables/fa_table_u_ff.c"
#include "../../tables/fa_table_w_b_ref.c"
#include "../../tables/fa_table_y_ref.c"
#include "../../tables/fa_table_correction.c"
#include "../../tables/fa_table_model.c"
#include "../../tables/fa_table_ident.c"
#include "../../tables/fa_tables_index.c"

#include <stddef.h>
#include <string.h>

void setUp(void) {}
void tearDown(void) {}

static const char *const expected_units[FA_TABLE_COUNT] = {
    "V", "m", "m,m/s,m/s^2", "m", "SI", "V",
};
static const uint32_t expected_cols[FA_TABLE_COUNT] = {1u, 1u, 3u, 1u, 1u, 1u};

static size_t element_size(const fa_table_t *t)
{
    return t->format == FA_FORMAT_Q15 ? sizeof(int16_t) : sizeof(float);
}

static void test_directory_lists_every_id_in_order(void)
{
    for (uint32_t id = 1u; id <= FA_TABLE_COUNT; ++id) {
        const fa_table_t *t = fa_tables[id - 1u];
        TEST_ASSERT_NOT_NULL(t);
        TEST_ASSERT_EQUAL_UINT32(id, t->id);
    }
    TEST_ASSERT_EQUAL_PTR(&fa_table_u_ff, fa_tables[FA_TABLE_U_FF - 1]);
    TEST_ASSERT_EQUAL_PTR(&fa_table_model, fa_tables[FA_TABLE_MODEL - 1]);
}

static void test_headers_match_the_contract(void)
{
    for (uint32_t id = 1u; id <= FA_TABLE_COUNT; ++id) {
        const fa_table_t *t = fa_tables[id - 1u];
        TEST_ASSERT_EQUAL_HEX32(FA_TABLE_MAGIC, t->magic);
        TEST_ASSERT_EQUAL_UINT16(FA_TABLE_SCHEMA, t->schema);
        TEST_ASSERT_TRUE(t->format == FA_FORMAT_F32 || t->format == FA_FORMAT_Q15);
        TEST_ASSERT_EQUAL_UINT32(expected_cols[id - 1u], t->cols);
        TEST_ASSERT_TRUE(t->rows >= 1u);
        TEST_ASSERT_NOT_NULL(t->data);
        /* units: NUL-terminated inside the 16 bytes, NUL-padded after */
        TEST_ASSERT_EQUAL_STRING(expected_units[id - 1u], t->units);
        for (size_t k = strlen(t->units); k < sizeof t->units; ++k) TEST_ASSERT_EQUAL_CHAR(0, t->units[k]);
        if (t->format == FA_FORMAT_F32) TEST_ASSERT_EQUAL_FLOAT(1.0f, t->scale);
        else TEST_ASSERT_TRUE(t->scale > 0.0f);
    }
}

/* fa_tables.h: the header fields little-endian without padding (crc32 and data left out). */
static uint32_t header_crc(const fa_table_t *t)
{
    uint8_t h[56];
    uint32_t w[8];
    w[0] = t->magic;
    w[1] = (uint32_t)t->schema | ((uint32_t)t->format << 16);
    w[2] = t->id;
    w[3] = t->rows;
    w[4] = t->cols;
    memcpy(&w[5], &t->period_s, 4);
    memcpy(&w[6], &t->t0_s, 4);
    memcpy(&w[7], &t->scale, 4);
    for (unsigned i = 0; i < 8u; ++i) {
        for (unsigned b = 0; b < 4u; ++b) h[4u * i + b] = (uint8_t)(w[i] >> (8u * b));
    }
    memcpy(h + 32, t->units, 16);
    memcpy(h + 48, t->config_hash, 8);
    return fa_crc32(0u, h, sizeof h);
}

static void test_every_crc_matches_the_stored_header_and_data(void)
{
    for (uint32_t id = 1u; id <= FA_TABLE_COUNT; ++id) {
        const fa_table_t *t = fa_tables[id - 1u];
        size_t n = (size_t)t->rows * t->cols * element_size(t);
        TEST_ASSERT_EQUAL_HEX32(t->crc32, fa_crc32(header_crc(t), t->data, n));
        /* the data alone is not what the header carries: the header is under the CRC */
        TEST_ASSERT_NOT_EQUAL(t->crc32, fa_crc32(0u, t->data, n));
    }
}

static void test_a_flipped_bit_is_caught(void)
{
    /* The boot check can fail: one flipped bit of a copy of the MODEL data changes its CRC. */
    static fa_model_t copy;
    memcpy(&copy, fa_table_model.data, sizeof copy);
    ((uint8_t *)&copy)[sizeof copy / 2u] ^= 0x10u;
    TEST_ASSERT_NOT_EQUAL(fa_table_model.crc32, fa_crc32(0u, &copy, sizeof copy));
}

static void test_time_series_share_grid_and_config(void)
{
    const fa_table_t *model = &fa_table_model;
    for (uint32_t id = 1u; id <= FA_TABLE_COUNT; ++id) {
        const fa_table_t *t = fa_tables[id - 1u];
        TEST_ASSERT_EQUAL_MEMORY(model->config_hash, t->config_hash, sizeof t->config_hash);
        /* one period and one start for every table, MODEL included (fa_tables.h) */
        TEST_ASSERT_EQUAL_FLOAT(fa_table_y_ref.period_s, t->period_s);
        TEST_ASSERT_EQUAL_FLOAT(fa_table_y_ref.t0_s, t->t0_s);
        if (id == FA_TABLE_MODEL) continue;
        TEST_ASSERT_TRUE(t->period_s > 0.0f);
        TEST_ASSERT_TRUE(t->rows >= 2u);
    }
    /* the loop streams y_ref and the correction on the same grid */
    TEST_ASSERT_EQUAL_UINT32(fa_table_y_ref.rows, fa_table_correction.rows);
    TEST_ASSERT_EQUAL_FLOAT(fa_table_y_ref.period_s, fa_table_correction.period_s);
    TEST_ASSERT_EQUAL_UINT32(fa_table_u_ff.rows, fa_table_w_b_ref.rows);
}

static void test_model_table_is_an_fa_model_t(void)
{
    const fa_model_t *m = (const fa_model_t *)fa_table_model.data;
    TEST_ASSERT_EQUAL_UINT32(FA_FORMAT_F32, fa_table_model.format);
    TEST_ASSERT_EQUAL_UINT32((uint32_t)FA_MODEL_FLOATS, fa_table_model.rows);
    TEST_ASSERT_EQUAL_FLOAT(fa_table_model.period_s, m->period_s); /* discretised at it */
    TEST_ASSERT_TRUE(m->n >= 1.0f && m->n <= (float)FA_MODEL_MAX_N);
    TEST_ASSERT_EQUAL_FLOAT((float)(int)m->n, m->n);
    /* drive constants are physical (positive) */
    TEST_ASSERT_TRUE(m->R > 0.0f && m->K_tau > 0.0f && m->K_b > 0.0f && m->r1 > 0.0f);
    TEST_ASSERT_TRUE(m->supply_V > 0.0f);
    /* padding beyond 2n x 2n stays zero */
    unsigned s = 2u * (unsigned)m->n;
    for (unsigned i = 0; i < FA_MODEL_MAX_STATE; ++i)
        for (unsigned j = 0; j < FA_MODEL_MAX_STATE; ++j)
            if (i >= s || j >= s) TEST_ASSERT_EQUAL_FLOAT(0.0f, m->A[i * FA_MODEL_MAX_STATE + j]);
}

#if defined(__arm__)
extern const char __fa_tables_start[], __fa_tables_end[];

static void test_directory_is_first_in_the_section(void)
{
    TEST_ASSERT_EQUAL_PTR(__fa_tables_start, (const void *)fa_tables);
    for (uint32_t id = 1u; id <= FA_TABLE_COUNT; ++id) {
        const char *t = (const char *)fa_tables[id - 1u];
        const char *d = (const char *)fa_tables[id - 1u]->data;
        TEST_ASSERT_TRUE(t >= __fa_tables_start && t + sizeof(fa_table_t) <= __fa_tables_end);
        TEST_ASSERT_TRUE(d >= __fa_tables_start && d < __fa_tables_end);
    }
}
#endif

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_directory_lists_every_id_in_order);
    RUN_TEST(test_headers_match_the_contract);
    RUN_TEST(test_every_crc_matches_the_stored_header_and_data);
    RUN_TEST(test_a_flipped_bit_is_caught);
    RUN_TEST(test_time_series_share_grid_and_config);
    RUN_TEST(test_model_table_is_an_fa_model_t);
#if defined(__arm__)
    RUN_TEST(test_directory_is_first_in_the_section);
#endif
    return UNITY_END();
}
