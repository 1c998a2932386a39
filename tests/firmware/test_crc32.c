#include "unity.h"
#include "crc32.h"

#include <string.h>

void setUp(void) {}
void tearDown(void) {}

static void test_check_value_of_123456789(void)
{
    /* The standard check value of CRC-32/ISO-HDLC. */
    TEST_ASSERT_EQUAL_HEX32(0xCBF43926u, fa_crc32(0u, "123456789", 9u));
}

static void test_empty_input_is_zero(void)
{
    TEST_ASSERT_EQUAL_HEX32(0u, fa_crc32(0u, "", 0u));
}

static void test_incremental_equals_one_shot(void)
{
    const char *msg = "The quick brown fox jumps over the lazy dog";
    size_t n = strlen(msg);
    uint32_t whole = fa_crc32(0u, msg, n);
    uint32_t split = fa_crc32(fa_crc32(0u, msg, 10u), msg + 10, n - 10u);
    TEST_ASSERT_EQUAL_HEX32(0x414FA339u, whole);
    TEST_ASSERT_EQUAL_HEX32(whole, split);
}

static void test_single_bit_flip_changes_crc(void)
{
    uint8_t buf[64];
    for (unsigned i = 0; i < sizeof buf; ++i) buf[i] = (uint8_t)(i * 37u);
    uint32_t ref = fa_crc32(0u, buf, sizeof buf);
    for (unsigned bit = 0; bit < 8u * sizeof buf; ++bit) {
        buf[bit / 8u] ^= (uint8_t)(1u << (bit % 8u));
        TEST_ASSERT_NOT_EQUAL(ref, fa_crc32(0u, buf, sizeof buf));
        buf[bit / 8u] ^= (uint8_t)(1u << (bit % 8u));
    }
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_check_value_of_123456789);
    RUN_TEST(test_empty_input_is_zero);
    RUN_TEST(test_incremental_equals_one_shot);
    RUN_TEST(test_single_bit_flip_changes_crc);
    return UNITY_END();
}
