/* Table streamer: linear interpolation between samples, hold of the first sample before t0
 * and of the last after the end, several columns, F32 and Q15 storage. */
#include "unity.h"
#include "streamer.h"

#include <float.h>
#include <math.h>
#include <string.h>

void setUp(void) {}
void tearDown(void) {}

/* What fa_stream_sample resolves at time t on the segment a -> b (period T from t0): the float
 * t is the asked time to half an ulp, and (t - t0) / T rounds twice more (2 eps relative to the
 * position), each unit of position moves the value by |b - a|; a + frac (b - a) rounds three
 * times (3 eps of the larger end). E.g. 0.52f is 1.9e-8 s early, 7.6e-6 on a 4-per-10-ms segment. */
static float resolution(float t, float t0, float period, float a, float b)
{
    float half_ulp_t = 0.5f * (nextafterf(t, INFINITY) - t);
    float pos = (t - t0) / period;
    float big = fabsf(a) > fabsf(b) ? fabsf(a) : fabsf(b);
    return fabsf(b - a) * (half_ulp_t / period + 2.0f * FLT_EPSILON * pos) + 3.0f * FLT_EPSILON * big;
}

static fa_table_t make(const void *data, uint32_t rows, uint32_t cols, uint16_t format, float scale)
{
    fa_table_t t;
    memset(&t, 0, sizeof t);
    t.magic = FA_TABLE_MAGIC;
    t.schema = FA_TABLE_SCHEMA;
    t.format = format;
    t.id = FA_TABLE_Y_REF;
    t.rows = rows;
    t.cols = cols;
    t.period_s = 0.01f;
    t.t0_s = 0.5f;
    t.scale = scale;
    t.data = data;
    return t;
}

static void test_interpolates_between_samples(void)
{
    static const float v[4] = {1.0f, 3.0f, -1.0f, 0.0f};
    fa_table_t t = make(v, 4, 1, FA_FORMAT_F32, 1.0f);
    fa_stream_t s;
    float out;
    fa_stream_init(&s, &t);
    fa_stream_sample(&s, 0.5f, &out);    TEST_ASSERT_EQUAL_FLOAT(1.0f, out);
    /* at 0.52 s the float time may fall on either side of the sample: the steeper segment */
    fa_stream_sample(&s, 0.5025f, &out);
    TEST_ASSERT_FLOAT_WITHIN(resolution(0.5025f, 0.5f, 0.01f, 1.0f, 3.0f), 1.5f, out);
    fa_stream_sample(&s, 0.515f, &out);
    TEST_ASSERT_FLOAT_WITHIN(resolution(0.515f, 0.5f, 0.01f, 3.0f, -1.0f), 1.0f, out);
    fa_stream_sample(&s, 0.52f, &out);
    TEST_ASSERT_FLOAT_WITHIN(resolution(0.52f, 0.5f, 0.01f, 3.0f, -1.0f), -1.0f, out);
    fa_stream_sample(&s, 0.525f, &out);
    TEST_ASSERT_FLOAT_WITHIN(resolution(0.525f, 0.5f, 0.01f, -1.0f, 0.0f), -0.5f, out);
    TEST_ASSERT_FLOAT_WITHIN(1e-6f, 0.53f, s.t_end);
}

static void test_holds_first_before_and_last_after(void)
{
    static const float v[3] = {2.0f, 4.0f, 7.0f};
    fa_table_t t = make(v, 3, 1, FA_FORMAT_F32, 1.0f);
    fa_stream_t s;
    float out;
    fa_stream_init(&s, &t);
    fa_stream_sample(&s, -10.0f, &out); TEST_ASSERT_EQUAL_FLOAT(2.0f, out);
    fa_stream_sample(&s, 0.0f, &out);   TEST_ASSERT_EQUAL_FLOAT(2.0f, out);
    fa_stream_sample(&s, NAN, &out);    TEST_ASSERT_EQUAL_FLOAT(2.0f, out);
    fa_stream_sample(&s, 0.52f, &out);  /* the end, or a hair before it on the last segment */
    TEST_ASSERT_FLOAT_WITHIN(resolution(0.52f, 0.5f, 0.01f, 4.0f, 7.0f), 7.0f, out);
    fa_stream_sample(&s, 99.0f, &out);  TEST_ASSERT_EQUAL_FLOAT(7.0f, out);
    fa_stream_sample(&s, INFINITY, &out); TEST_ASSERT_EQUAL_FLOAT(7.0f, out);
}

static void test_single_row_table_is_constant(void)
{
    static const float v[1] = {5.0f};
    fa_table_t t = make(v, 1, 1, FA_FORMAT_F32, 1.0f);
    fa_stream_t s;
    float out;
    fa_stream_init(&s, &t);
    fa_stream_sample(&s, 0.7f, &out);
    TEST_ASSERT_EQUAL_FLOAT(5.0f, out);
}

static void test_columns_interpolate_independently(void)
{
    static const float v[6] = {0.0f, 10.0f, 100.0f, 1.0f, 20.0f, 300.0f};
    fa_table_t t = make(v, 2, 3, FA_FORMAT_F32, 1.0f);
    fa_stream_t s;
    float out[3];
    fa_stream_init(&s, &t);
    fa_stream_sample(&s, 0.5075f, out);
    TEST_ASSERT_FLOAT_WITHIN(1e-4f, 0.75f, out[0]);
    TEST_ASSERT_FLOAT_WITHIN(1e-3f, 17.5f, out[1]);
    TEST_ASSERT_FLOAT_WITHIN(1e-2f, 250.0f, out[2]);
}

static void test_q15_values_are_scaled(void)
{
    static const int16_t v[3] = {-32768, 16384, 32767};
    fa_table_t t = make(v, 3, 1, FA_FORMAT_Q15, 8.0f);
    fa_stream_t s;
    float out;
    t.period_s = 0.0078125f; /* 2^-7 s: the sample times are exact in float */
    fa_stream_init(&s, &t);
    fa_stream_sample(&s, 0.5f, &out);        TEST_ASSERT_EQUAL_FLOAT(-8.0f, out);
    fa_stream_sample(&s, 0.5078125f, &out);  TEST_ASSERT_EQUAL_FLOAT(4.0f, out);
    fa_stream_sample(&s, 0.50390625f, &out); TEST_ASSERT_EQUAL_FLOAT(-2.0f, out);
    fa_stream_sample(&s, 1.0f, &out);   TEST_ASSERT_FLOAT_WITHIN(1e-5f, 8.0f * 32767.0f / 32768.0f, out);
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_interpolates_between_samples);
    RUN_TEST(test_holds_first_before_and_last_after);
    RUN_TEST(test_single_row_table_is_constant);
    RUN_TEST(test_columns_interpolate_independently);
    RUN_TEST(test_q15_values_are_scaled);
    return UNITY_END();
}
