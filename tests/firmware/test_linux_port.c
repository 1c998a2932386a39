/* The Linux binary (FA_LINUX_BIN) on its loopback double: a lockstep run to its step limit,
 * the watchdog's timer when the SYNCs stop while running, clean exit with status 0 on SIGTERM
 * and SIGINT while stepping on the clock, usage errors, and a clean error where the kernel has
 * no CAN. Host only (fork/exec). */
#include "unity.h"

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

void setUp(void) {}
void tearDown(void) {}

static char output[4096];

/* Run the binary with args; optionally send sig after delay_ms. Returns the exit status
 * (or 128 + signal number when it died of a signal), output captured in `output`. */
static int run(const char *const *args, int sig, int delay_ms, double *seconds)
{
    int pipefd[2];
    pid_t pid;
    int status = 0;
    ssize_t n, total = 0;
    struct timespec t0, t1;
    TEST_ASSERT_EQUAL_INT(0, pipe(pipefd));
    clock_gettime(CLOCK_MONOTONIC, &t0);
    pid = fork();
    TEST_ASSERT_TRUE(pid >= 0);
    if (pid == 0) {
        dup2(pipefd[1], 1);
        dup2(pipefd[1], 2);
        close(pipefd[0]);
        execv(FA_LINUX_BIN, (char *const *)args);
        _exit(127);
    }
    close(pipefd[1]);
    if (sig != 0) {
        struct timespec d = {delay_ms / 1000, (delay_ms % 1000) * 1000000L};
        nanosleep(&d, NULL);
        kill(pid, sig);
    }
    while ((n = read(pipefd[0], output + total, sizeof output - 1u - (size_t)total)) > 0) total += n;
    output[total] = '\0';
    close(pipefd[0]);
    waitpid(pid, &status, 0);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    if (seconds) *seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

static void test_lockstep_loopback_runs_to_the_step_limit(void)
{
    const char *args[] = {FA_LINUX_BIN, "--loopback", "--lockstep", "--mode", "loop",
                          "--tables", "fixture", "--steps", "2600", NULL};
    TEST_ASSERT_EQUAL_INT(0, run(args, 0, 0, NULL));
    TEST_ASSERT_NOT_NULL(strstr(output, "steps=2600 "));
    TEST_ASSERT_NOT_NULL(strstr(output, "state=done fault=none"));
    TEST_ASSERT_NOT_NULL(strstr(output, "rejected=0,0,0,0"));
}

static double field(const char *name)
{
    const char *p = strstr(output, name);
    TEST_ASSERT_NOT_NULL(p);
    return atof(p + strlen(name));
}

/* Mid-move (step 1000 of the fixture's 0.5..1.5 s move) the double is driven ... */
static void test_lockstep_drives_the_double_mid_move(void)
{
    const char *args[] = {FA_LINUX_BIN, "--loopback", "--lockstep", "--mode", "loop",
                          "--tables", "fixture", "--steps", "1000", NULL};
    TEST_ASSERT_EQUAL_INT(0, run(args, 0, 0, NULL));
    TEST_ASSERT_NOT_NULL(strstr(output, "state=running fault=none"));
    TEST_ASSERT_TRUE(field("loopback_volts=") != 0.0);
}

/* ... and when its SYNCs stop there, the timerfd wakes the loop, the watchdog faults and the
 * double's last COMMAND is 0 V, no earlier than the bound (the default 100 ms, and 20 ms). */
static void test_watchdog_faults_when_the_syncs_stop(void)
{
    const char *dflt[] = {FA_LINUX_BIN, "--loopback", "--lockstep", "--mode", "loop", "--tables",
                          "fixture", "--loopback-sync-stop", "1000", NULL};
    const char *short_bound[] = {FA_LINUX_BIN, "--loopback", "--lockstep", "--mode", "loop", "--tables",
                                 "fixture", "--loopback-sync-stop", "1000", "--watchdog-ms", "20", NULL};
    TEST_ASSERT_EQUAL_INT(0, run(dflt, 0, 0, NULL));
    printf("%s", output);
    TEST_ASSERT_NOT_NULL(strstr(output, "steps=1000 "));
    TEST_ASSERT_NOT_NULL(strstr(output, "state=fault fault=watchdog"));
    TEST_ASSERT_EQUAL_FLOAT(0.0f, (float)field("loopback_volts="));
    TEST_ASSERT_EQUAL_FLOAT(100.0f, (float)field("watchdog_bound_ms="));
    TEST_ASSERT_TRUE(field("watchdog_ms=") > 100.0);
    TEST_ASSERT_EQUAL_INT(0, run(short_bound, 0, 0, NULL));
    printf("%s", output);
    TEST_ASSERT_NOT_NULL(strstr(output, "state=fault fault=watchdog"));
    TEST_ASSERT_EQUAL_FLOAT(20.0f, (float)field("watchdog_bound_ms="));
    TEST_ASSERT_TRUE(field("watchdog_ms=") > 20.0);
}

static void signal_ends_the_clock_run_cleanly(int sig)
{
    /* a loaded machine wakes late: deadline faults off, the run must still end on the signal */
    const char *args[] = {FA_LINUX_BIN, "--loopback", "--mode", "loop", "--tables", "fixture",
                          "--deadline-misses", "0", NULL};
    double seconds;
    char want[32];
    TEST_ASSERT_EQUAL_INT(0, run(args, sig, 300, &seconds));
    snprintf(want, sizeof want, "signal=%d ", sig);
    TEST_ASSERT_NOT_NULL(strstr(output, want));
    TEST_ASSERT_TRUE(seconds < 3.0);
    TEST_ASSERT_NULL(strstr(output, "steps=0 ")); /* it did step on the clock */
}

static void test_sigterm_ends_the_run_cleanly(void) { signal_ends_the_clock_run_cleanly(SIGTERM); }
static void test_sigint_ends_the_run_cleanly(void) { signal_ends_the_clock_run_cleanly(SIGINT); }

static void test_usage_errors_exit_2(void)
{
    const char *none[] = {FA_LINUX_BIN, NULL};
    const char *both[] = {FA_LINUX_BIN, "--loopback", "--iface", "vcan0", NULL};
    const char *mode[] = {FA_LINUX_BIN, "--loopback", "--mode", "fast", NULL};
    const char *steps[] = {FA_LINUX_BIN, "--loopback", "--steps", "-3", NULL};
    const char *unknown[] = {FA_LINUX_BIN, "--loopback", "--bogus", "1", NULL};
    const char *misses[] = {FA_LINUX_BIN, "--loopback", "--deadline-misses", "x", NULL};
    const char *wd0[] = {FA_LINUX_BIN, "--loopback", "--watchdog-ms", "0", NULL};
    const char *stop_clock[] = {FA_LINUX_BIN, "--loopback", "--loopback-sync-stop", "5", NULL};
    TEST_ASSERT_EQUAL_INT(2, run(none, 0, 0, NULL));
    TEST_ASSERT_EQUAL_INT(2, run(both, 0, 0, NULL));
    TEST_ASSERT_EQUAL_INT(2, run(mode, 0, 0, NULL));
    TEST_ASSERT_EQUAL_INT(2, run(steps, 0, 0, NULL));
    TEST_ASSERT_EQUAL_INT(2, run(misses, 0, 0, NULL));
    TEST_ASSERT_EQUAL_INT(2, run(wd0, 0, 0, NULL));
    TEST_ASSERT_EQUAL_INT(2, run(stop_clock, 0, 0, NULL));
    TEST_ASSERT_EQUAL_INT(2, run(unknown, 0, 0, NULL));
    TEST_ASSERT_NOT_NULL(strstr(output, "usage:"));
}

static void test_missing_can_interface_is_an_error_not_a_crash(void)
{
    const char *args[] = {FA_LINUX_BIN, "--iface", "flexarm-none0", "--steps", "1", NULL};
    TEST_ASSERT_EQUAL_INT(1, run(args, 0, 0, NULL));
    TEST_ASSERT_NOT_NULL(strstr(output, "cannot open CAN interface flexarm-none0"));
}

int main(void)
{
    UNITY_BEGIN();
    RUN_TEST(test_lockstep_loopback_runs_to_the_step_limit);
    RUN_TEST(test_lockstep_drives_the_double_mid_move);
    RUN_TEST(test_watchdog_faults_when_the_syncs_stop);
    RUN_TEST(test_sigterm_ends_the_run_cleanly);
    RUN_TEST(test_sigint_ends_the_run_cleanly);
    RUN_TEST(test_usage_errors_exit_2);
    RUN_TEST(test_missing_can_interface_is_an_error_not_a_crash);
    return UNITY_END();
}
