/* Supervisor state machine: the allowed transitions, refusals that change nothing, fault from
 * every state with the first cause latched, and clearing only when the cause is gone. */
#include "unity.h"
#include "supervisor.h"

void setUp(void) {}
void tearDown(void) {}

static fa_supervisor_t in_state(fa_state_t state)
{
    fa_supervisor_t s;
    fa_sup_boot(&s, FA_FAULT_NONE);
    s.state = state;
    return s;
}

static void test_boot_goes_idle_or_fault(void)
{
    fa_supervisor_t s;
    fa_sup_boot(&s, FA_FAULT_NONE);
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, s.state);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, s.fault);
    fa_sup_boot(&s, FA_FAULT_TABLE_CRC);
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, s.state);
    TEST_ASSERT_EQUAL(FA_FAULT_TABLE_CRC, s.fault);
}

static void test_nominal_sequence(void)
{
    fa_supervisor_t s = in_state(FA_STATE_IDLE);
    TEST_ASSERT_EQUAL_INT(1, fa_sup_request(&s, FA_REQ_SET_MODE, FA_MODE_LOOP, 0, 0));
    TEST_ASSERT_EQUAL_INT(1, fa_sup_request(&s, FA_REQ_ARM, 0, 1, 0));
    TEST_ASSERT_EQUAL(FA_STATE_ARMED, s.state);
    TEST_ASSERT_EQUAL_INT(1, fa_sup_request(&s, FA_REQ_SET_MODE, FA_MODE_FEEDFORWARD, 0, 0));
    TEST_ASSERT_EQUAL_INT(1, fa_sup_request(&s, FA_REQ_START, 0, 0, 0));
    TEST_ASSERT_EQUAL(FA_STATE_RUNNING, s.state);
    TEST_ASSERT_TRUE(fa_sup_driving(&s) && fa_sup_active(&s));
    fa_sup_finish(&s);
    TEST_ASSERT_EQUAL(FA_STATE_DONE, s.state);
    TEST_ASSERT_TRUE(fa_sup_driving(&s));
    TEST_ASSERT_EQUAL_INT(1, fa_sup_request(&s, FA_REQ_STOP, 0, 0, 0));
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, s.state);
    TEST_ASSERT_EQUAL(FA_MODE_FEEDFORWARD, s.mode);
    TEST_ASSERT_FALSE(fa_sup_active(&s));
}

/* Every request in every state: exactly the documented ones are allowed. */
static void test_transition_table(void)
{
    /* allowed[state][request], requests NONE..SET_MODE */
    static const int allowed[6][6] = {
        /* BOOT    */ {0, 0, 0, 0, 0, 0},
        /* IDLE    */ {0, 1, 0, 0, 0, 1},
        /* ARMED   */ {0, 0, 1, 1, 0, 1},
        /* RUNNING */ {0, 0, 0, 1, 0, 0},
        /* DONE    */ {0, 0, 0, 1, 0, 0},
        /* FAULT   */ {0, 0, 0, 0, 1, 0},
    };
    for (int st = 0; st <= FA_STATE_FAULT; ++st) {
        for (int req = 0; req <= FA_REQ_SET_MODE + 1; ++req) {
            fa_supervisor_t s = in_state((fa_state_t)st), before;
            int want = req <= FA_REQ_SET_MODE ? allowed[st][req] : 0;
            if (st == FA_STATE_FAULT) s.fault = FA_FAULT_DIVERGENCE;
            before = s;
            TEST_ASSERT_EQUAL_INT(want, fa_sup_request(&s, (fa_request_t)req, FA_MODE_LOOP, 1, 1));
            if (!want) {
                TEST_ASSERT_EQUAL(before.state, s.state);
                TEST_ASSERT_EQUAL(before.mode, s.mode);
                TEST_ASSERT_EQUAL(before.fault, s.fault);
            }
        }
    }
}

static void test_arm_and_clear_preconditions(void)
{
    fa_supervisor_t s = in_state(FA_STATE_IDLE);
    TEST_ASSERT_EQUAL_INT(0, fa_sup_request(&s, FA_REQ_ARM, 0, 0, 1));
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, s.state);
    fa_sup_fault(&s, FA_FAULT_SENSOR_RANGE);
    TEST_ASSERT_EQUAL_INT(0, fa_sup_request(&s, FA_REQ_CLEAR_FAULT, 0, 1, 0));
    TEST_ASSERT_EQUAL(FA_STATE_FAULT, s.state);
    TEST_ASSERT_EQUAL_INT(1, fa_sup_request(&s, FA_REQ_CLEAR_FAULT, 0, 1, 1));
    TEST_ASSERT_EQUAL(FA_STATE_IDLE, s.state);
    TEST_ASSERT_EQUAL(FA_FAULT_NONE, s.fault);
}

static void test_bad_modes_are_refused(void)
{
    fa_supervisor_t s = in_state(FA_STATE_IDLE);
    TEST_ASSERT_EQUAL_INT(0, fa_sup_request(&s, FA_REQ_SET_MODE, 0, 0, 0));
    TEST_ASSERT_EQUAL_INT(0, fa_sup_request(&s, FA_REQ_SET_MODE, FA_MODE_IDENT + 1u, 0, 0));
    TEST_ASSERT_EQUAL_INT(0, fa_sup_request(&s, FA_REQ_SET_MODE, 0xFFFFFFFFu, 0, 0));
    TEST_ASSERT_EQUAL(FA_MODE_BOTH, s.mode);
    /* the last valid code is the identification run */
    TEST_ASSERT_EQUAL_INT(1, fa_sup_request(&s, FA_REQ_SET_MODE, FA_MODE_IDENT, 0, 0));
    TEST_ASSERT_EQUAL(FA_MODE_IDENT, s.mode);
}

static void test_fault_from_every_state_latches_the_first_cause(void)
{
    for (int st = 0; st <= FA_STATE_FAULT; ++st) {
        fa_supervisor_t s = in_state((fa_state_t)st);
        if (st == FA_STATE_FAULT) s.fault = FA_FAULT_DEADLINE;
        fa_sup_fault(&s, FA_FAULT_SENSOR_TIMEOUT);
        fa_sup_fault(&s, FA_FAULT_DIVERGENCE);
        TEST_ASSERT_EQUAL(FA_STATE_FAULT, s.state);
        TEST_ASSERT_EQUAL(st == FA_STATE_FAULT ? FA_FAULT_DEADLINE : FA_FAULT_SENSOR_TIMEOUT, s.fault);
        fa_sup_finish(&s);
        TEST_ASSERT_EQUAL(FA_STATE_FAULT, s.state);
        TEST_ASSERT_FALSE(fa_sup_active(&s));
    }
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_boot_goes_idle_or_fault);
    RUN_TEST(test_nominal_sequence);
    RUN_TEST(test_transition_table);
    RUN_TEST(test_arm_and_clear_preconditions);
    RUN_TEST(test_bad_modes_are_refused);
    RUN_TEST(test_fault_from_every_state_latches_the_first_cause);
    return UNITY_END();
}
