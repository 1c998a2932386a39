/* Boot check of the serial arm's joint table set: a good set passes, and every way a set can
 * be wrong is refused with its reason and table id (sarm_tables.h). */
#include <math.h>

#include "unity.h"
#include "sarm_fixture.h"

static sx_set_t s;
static fa_joint_set_t set;

void setUp(void) { sx_build(&s, 3u, 16u, 0.0f); }
void tearDown(void) {}

static fa_fault_t check(void)
{
    return fa_joint_tables_check(s.list, FA_JOINT_TABLE_COUNT, NULL, &set);
}

static void refused(fa_joint_reason_t why, uint32_t id)
{
    fa_fault_t f = check();
    TEST_ASSERT_EQUAL_STRING(fa_joint_reason_name(why), fa_joint_reason_name(set.reason));
    TEST_ASSERT_EQUAL_UINT32(id, set.reason_id);
    TEST_ASSERT_EQUAL(why == FA_JR_CRC ? FA_FAULT_TABLE_CRC : FA_FAULT_TABLE_SCHEMA, f);
    TEST_ASSERT_NULL(set.by_id[0]);
    TEST_ASSERT_EQUAL_UINT32(0u, set.joints);
}

static void test_a_good_set_passes_in_any_order(void)
{
    const fa_table_t *rev[3] = {&s.t[2], &s.t[0], &s.t[1]};
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    TEST_ASSERT_EQUAL(FA_JR_NONE, set.reason);
    TEST_ASSERT_EQUAL_UINT32(3u, set.joints);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, fa_joint_tables_check(rev, 3u, NULL, &set));
    TEST_ASSERT_EQUAL_PTR(&s.t[0], set.by_id[0]);
    TEST_ASSERT_EQUAL_PTR(&s.t[2], set.by_id[2]);
}

static void test_the_list_itself(void)
{
    const fa_table_t *holes[3] = {&s.t[0], NULL, &s.t[2]};
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_joint_tables_check(NULL, 3u, NULL, &set));
    TEST_ASSERT_EQUAL(FA_JR_LIST, set.reason);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_joint_tables_check(s.list, FA_TABLE_MAX_LIST + 1u, NULL, &set));
    TEST_ASSERT_EQUAL(FA_JR_LIST, set.reason);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_joint_tables_check(holes, 3u, NULL, &set));
    TEST_ASSERT_EQUAL(FA_JR_LIST, set.reason);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_joint_tables_check(s.list, 2u, NULL, &set));
    TEST_ASSERT_EQUAL(FA_JR_MISSING, set.reason);
    TEST_ASSERT_EQUAL_UINT32(FA_TABLE_JOINT_LIMITS, set.reason_id);
}

static void test_a_region_bounds_headers_and_data(void)
{
    fa_table_region_t r;
    r.start = &s.t[0];
    r.end = &s.t[FA_JOINT_TABLE_COUNT]; /* the headers, not the data */
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_joint_tables_check(s.list, 3u, &r, &set));
    TEST_ASSERT_EQUAL(FA_JR_REGION, set.reason);
    TEST_ASSERT_EQUAL_UINT32(FA_TABLE_JOINT_SETPOINT, set.reason_id);
    r.start = s.sp;
    r.end = s.sp + 1;
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_SCHEMA, fa_joint_tables_check(s.list, 3u, &r, &set));
    TEST_ASSERT_EQUAL(FA_JR_REGION, set.reason);
    TEST_ASSERT_EQUAL_UINT32(0u, set.reason_id);
    s.t[1].data = NULL;
    refused(FA_JR_REGION, FA_TABLE_JOINT_NOMINAL);
}

static void test_magic_schema_id_format(void)
{
    s.t[0].magic ^= 1u;
    refused(FA_JR_MAGIC, 0u);
    setUp();
    s.t[1].schema = 1u;
    refused(FA_JR_SCHEMA, 0u);
    setUp();
    s.t[2].id = FA_TABLE_Y_REF; /* a rack-arm table is not a joint table */
    refused(FA_JR_ID, 0u);
    setUp();
    s.t[2].id = FA_TABLE_JOINT_SETPOINT;
    refused(FA_JR_DUPLICATE, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[0].format = 7u;
    refused(FA_JR_FORMAT, FA_TABLE_JOINT_SETPOINT);
}

static void test_shapes(void)
{
    s.t[0].cols = 0u;
    refused(FA_JR_SHAPE, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[0].cols = FA_JOINT_MAX + 1u; /* more joints than the set-point frame can address */
    refused(FA_JR_SHAPE, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[2].rows = 2u;
    refused(FA_JR_SHAPE, FA_TABLE_JOINT_LIMITS);
    setUp();
    s.t[0].rows = 0u;
    refused(FA_JR_SHAPE, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[1].rows = 15u;
    sx_recrc(&s);
    refused(FA_JR_SHAPE, FA_TABLE_JOINT_NOMINAL);
    setUp();
    s.t[1].cols = 2u;
    s.t[1].units[2] = '\0';
    sx_recrc(&s);
    refused(FA_JR_SHAPE, FA_TABLE_JOINT_NOMINAL);
    setUp();
    s.t[0].rows = FA_TABLE_MAX_ROWS; /* 2^24 rows x 3 x 4 bytes: refused before any read */
    refused(FA_JR_SIZE, FA_TABLE_JOINT_SETPOINT);
}

static void test_crc_over_header_and_data(void)
{
    s.sp[5] += 1e-6f;
    refused(FA_JR_CRC, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[2].t0_s = 1.0f; /* a header field under the CRC */
    refused(FA_JR_CRC, FA_TABLE_JOINT_LIMITS);
}

static void test_period_and_start(void)
{
    s.t[0].period_s = 1e-6f;
    sx_recrc(&s);
    refused(FA_JR_PERIOD, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[1].period_s = 0.02f;
    sx_recrc(&s);
    refused(FA_JR_PERIOD, FA_TABLE_JOINT_NOMINAL);
    setUp();
    s.t[0].t0_s = -0.5f;
    sx_recrc(&s);
    refused(FA_JR_T0, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[2].t0_s = 0.5f;
    sx_recrc(&s);
    refused(FA_JR_T0, FA_TABLE_JOINT_LIMITS);
}

static void test_scale_units_hash(void)
{
    s.t[0].scale = 2.0f;
    sx_recrc(&s);
    refused(FA_JR_SCALE, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[0].units[1] = 'd'; /* deg is no joint unit */
    sx_recrc(&s);
    refused(FA_JR_UNITS, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[0].units[5] = 'r'; /* more letters than joints */
    sx_recrc(&s);
    refused(FA_JR_UNITS, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.t[1].units[1] = 'm'; /* a prismatic joint in one table, revolute in the other */
    sx_recrc(&s);
    refused(FA_JR_UNITS, FA_TABLE_JOINT_NOMINAL);
    setUp();
    s.t[2].config_hash[3] ^= 0xFFu;
    sx_recrc(&s);
    refused(FA_JR_HASH, FA_TABLE_JOINT_LIMITS);
}

static void test_values(void)
{
    s.nom[4] = NAN;
    sx_recrc(&s);
    refused(FA_JR_NONFINITE, FA_TABLE_JOINT_NOMINAL);
    setUp();
    s.lim[1] = 0.0f;
    sx_recrc(&s);
    refused(FA_JR_LIMITS, FA_TABLE_JOINT_LIMITS);
    setUp();
    s.sp[7 * 3 + 2] += 0.02f; /* a jump of 2e-2 rad against a bound of 1e-2 */
    sx_recrc(&s);
    refused(FA_JR_JUMP, FA_TABLE_JOINT_SETPOINT);
    setUp();
    s.nom[9 * 3 + 0] = -0.011f;
    sx_recrc(&s);
    refused(FA_JR_JUMP, FA_TABLE_JOINT_NOMINAL);
}

static void test_q15_tables_read_through_their_scale(void)
{
    float scale = 4e-3f;
    for (uint32_t i = 0; i < s.rows * s.n; ++i) {
        s.sp_q15[i] = (int16_t)lrintf(s.sp[i] / scale * 32768.0f);
    }
    s.t[0].format = FA_FORMAT_Q15;
    s.t[0].scale = scale;
    s.t[0].data = s.sp_q15;
    sx_recrc(&s);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, check());
    TEST_ASSERT_FLOAT_WITHIN(0.5f * scale / 32768.0f, s.sp[15 * 3 + 2], fa_joint_value(&s.t[0], 15 * 3 + 2));
    s.t[0].scale = -scale;
    sx_recrc(&s);
    refused(FA_JR_SCALE, FA_TABLE_JOINT_SETPOINT);
}

static void test_reason_names(void)
{
    TEST_ASSERT_EQUAL_STRING("none", fa_joint_reason_name(FA_JR_NONE));
    TEST_ASSERT_EQUAL_STRING("jump", fa_joint_reason_name(FA_JR_JUMP));
    TEST_ASSERT_EQUAL_STRING("?", fa_joint_reason_name(FA_JR_COUNT));
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_a_good_set_passes_in_any_order);
    RUN_TEST(test_the_list_itself);
    RUN_TEST(test_a_region_bounds_headers_and_data);
    RUN_TEST(test_magic_schema_id_format);
    RUN_TEST(test_shapes);
    RUN_TEST(test_crc_over_header_and_data);
    RUN_TEST(test_period_and_start);
    RUN_TEST(test_scale_units_hash);
    RUN_TEST(test_values);
    RUN_TEST(test_q15_tables_read_through_their_scale);
    RUN_TEST(test_reason_names);
    return UNITY_END();
}
