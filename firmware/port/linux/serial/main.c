/* flexarm-serial: the serial-arm build of the firmware core (sarm.h) on Linux, over SocketCAN.
 *
 *   flexarm-serial --iface NAME [--lockstep] [--nominal] [--steps N] [--tables host|fixture]
 *                  [--deadline-misses N] [--watchdog-ms N] [--quiet]
 *
 * Streams the joint set-point table (or with --nominal the nominal one) to the joint drives,
 * one JOINT_SETPOINT per joint per step. Clock mode steps on clock_nanosleep(TIMER_ABSTIME) at
 * the tables' period; lockstep runs one step per fresh SYNC. The watchdog (fa_sarm_watchdog)
 * runs after every wake-up; in lockstep a timerfd wakes the loop every tenth of its bound
 * (default 100 ms, --watchdog-ms). SIGINT/SIGTERM end the run: the hold frames go out, the
 * summary line is printed, exit 0. The tables are the ones linked in (a tables folder written
 * from a dh_arm config: fa_joint_tables[] of fa_tables_index.h) or the test set of
 * tests/firmware/sarm_fixture.h (3 joints), built at start-up. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include "sarm.h"
#include "sarm_fixture.h"
#include "socketcan.h"

#ifdef FA_HAVE_JOINT_TABLES
#include "fa_tables_index.h"
#endif

static volatile sig_atomic_t stop_signal = 0;

static void on_signal(int sig)
{
    stop_signal = sig;
}

static uint64_t now_us(void *user)
{
    struct timespec ts;
    (void)user;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

typedef struct {
    const char *iface;
    int lockstep, nominal, fixture, quiet;
    unsigned long steps;
    long deadline_misses;
    unsigned long watchdog_ms;
} options_t;

#define WATCHDOG_LOCKSTEP_US 100000u

static int usage(const char *msg)
{
    fprintf(stderr, "flexarm-serial: %s\n"
            "usage: flexarm-serial --iface NAME [--lockstep] [--nominal] [--steps N]\n"
            "                      [--tables host|fixture] [--deadline-misses N] [--watchdog-ms N]\n"
            "                      [--quiet]\n", msg);
    return 2;
}

static int have_host_tables(void)
{
#ifdef FA_HAVE_JOINT_TABLES
    return 1;
#else
    return 0;
#endif
}

static int count_arg(const char *v, unsigned long lo, unsigned long hi, unsigned long *out)
{
    char *end;
    errno = 0;
    *out = strtoul(v, &end, 10);
    return errno == 0 && *end == '\0' && v[0] != '-' && *out >= lo && *out <= hi;
}

static int parse(int argc, char **argv, options_t *o)
{
    memset(o, 0, sizeof *o);
    o->deadline_misses = -1;
    o->fixture = !have_host_tables();
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        unsigned long n;
        if (strcmp(a, "--lockstep") == 0) { o->lockstep = 1; continue; }
        if (strcmp(a, "--nominal") == 0) { o->nominal = 1; continue; }
        if (strcmp(a, "--quiet") == 0) { o->quiet = 1; continue; }
        if (v == NULL) return usage("option needs a value or is unknown");
        if (strcmp(a, "--iface") == 0) {
            o->iface = v;
        } else if (strcmp(a, "--steps") == 0) {
            if (!count_arg(v, 0u, 0xFFFFFFFFu, &o->steps)) return usage("--steps needs a count");
        } else if (strcmp(a, "--deadline-misses") == 0) {
            if (!count_arg(v, 0u, 1000000u, &n)) return usage("--deadline-misses needs a count (0: never fault)");
            o->deadline_misses = (long)n;
        } else if (strcmp(a, "--watchdog-ms") == 0) {
            if (!count_arg(v, 1u, 600000u, &o->watchdog_ms)) return usage("--watchdog-ms needs a count in 1..600000");
        } else if (strcmp(a, "--tables") == 0) {
            if (strcmp(v, "fixture") == 0) o->fixture = 1;
            /* constant for one build, not for the source: with or without FA_HAVE_JOINT_TABLES */
            /* cppcheck-suppress knownConditionTrueFalse */
            else if (strcmp(v, "host") == 0 && have_host_tables()) o->fixture = 0;
            else return usage("--tables is host (when joint tables were linked) or fixture");
        } else {
            return usage("unknown option");
        }
        ++i;
    }
    if (o->iface == NULL) return usage("--iface is required");
    return 0;
}

static const char *const state_names[] = {"boot", "idle", "armed", "running", "done", "fault"};
static const char *const fault_names[] = {"none", "table_crc", "table_schema", "sensor_timeout",
                                          "sensor_range", "divergence", "deadline", "nonfinite",
                                          "watchdog"};

static fa_sarm_t ctrl;
static fa_socketcan_t can_port;
static sx_set_t fixture_set;
static unsigned long steps_run;
static int timer_fd = -1;

static int done(const options_t *o)
{
    return stop_signal != 0 || (o->steps != 0u && steps_run >= o->steps);
}

static int watchdog_timer(uint64_t bound_us)
{
    struct itimerspec it;
    uint64_t tick = bound_us / 10u < 100u ? 100u : bound_us / 10u;
    int fd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    if (fd < 0) return -1;
    it.it_interval.tv_sec = (time_t)(tick / 1000000u);
    it.it_interval.tv_nsec = (long)(tick % 1000000u) * 1000L;
    it.it_value = it.it_interval;
    if (timerfd_settime(fd, 0, &it, NULL) != 0) {
        close(fd);
        return -1;
    }
    return fd;
}

static int run_lockstep(const options_t *o)
{
    fa_frame_t f;
    struct pollfd p[2];
    uint64_t ticks;
    while (!done(o)) {
        nfds_t n = 0;
        p[n].fd = can_port.fd; p[n].events = POLLIN; p[n].revents = 0; n++;
        if (timer_fd >= 0) { p[n].fd = timer_fd; p[n].events = POLLIN; p[n].revents = 0; n++; }
        if (poll(p, n, 100) > 0 && n > 1u && (p[1].revents & POLLIN)) {
            if (read(timer_fd, &ticks, sizeof ticks) < 0) ticks = 0u;
        }
        (void)fa_sarm_watchdog(&ctrl, now_us(NULL));
        for (;;) {
            int got = fa_socketcan_recv(&can_port, &f);
            if (got < 0) return 1;
            if (got == 0) break;
            if (fa_sarm_on_frame(&ctrl, &f)) {
                fa_sarm_step(&ctrl, now_us(NULL));
                steps_run++;
                if (done(o)) break;
            }
        }
    }
    return 0;
}

static int run_clock(const options_t *o)
{
    uint64_t period_ns = (uint64_t)ctrl.period_us * 1000u;
    struct timespec next;
    if (period_ns == 0u) period_ns = 10000000u; /* tables refused: report at 100 Hz */
    clock_gettime(CLOCK_MONOTONIC, &next);
    while (!done(o)) {
        uint64_t release;
        next.tv_nsec += (long)period_ns;
        while (next.tv_nsec >= 1000000000L) { next.tv_nsec -= 1000000000L; next.tv_sec++; }
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR) {
            if (stop_signal) return 0;
        }
        release = (uint64_t)next.tv_sec * 1000000u + (uint64_t)next.tv_nsec / 1000u;
        if (now_us(NULL) > release + 10u * (period_ns / 1000u)) clock_gettime(CLOCK_MONOTONIC, &next);
        (void)fa_sarm_watchdog(&ctrl, now_us(NULL));
        (void)fa_sarm_poll(&ctrl, 64u);
        fa_sarm_step(&ctrl, release);
        steps_run++;
    }
    return 0;
}

int main(int argc, char **argv)
{
    options_t o;
    const fa_table_t *const *tables = NULL;
    uint32_t count = FA_JOINT_TABLE_COUNT;
    fa_port_t port;
    struct sigaction sa;
    fa_supervisor_t final;
    int rc;

    if (parse(argc, argv, &o) != 0) return 2;
    if (o.fixture) {
        sx_build(&fixture_set, 3u, 50u, 0.0f);
        tables = fixture_set.list;
    }
#ifdef FA_HAVE_JOINT_TABLES
    else {
        tables = fa_joint_tables;
    }
#endif
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    if (fa_socketcan_open(&can_port, o.iface) != 0) {
        fprintf(stderr, "flexarm-serial: cannot open CAN interface %s: %s\n", o.iface, strerror(errno));
        return 1;
    }
    port.user = &can_port;
    port.send = fa_socketcan_send;
    port.recv = fa_socketcan_recv;
    port.now_us = now_us;
    fa_sarm_init(&ctrl, &port, tables, count, o.lockstep);
    if (o.nominal) (void)fa_sarm_set_nominal(&ctrl, 1);
    if (o.deadline_misses >= 0) ctrl.deadline_misses_max = (uint32_t)o.deadline_misses;
    if (o.watchdog_ms != 0u) ctrl.watchdog_us = (uint64_t)o.watchdog_ms * 1000u;
    else if (o.lockstep) ctrl.watchdog_us = WATCHDOG_LOCKSTEP_US;
    if (ctrl.sup.state == FA_STATE_FAULT) {
        fprintf(stderr, "flexarm-serial: table check failed (%s: %s, table id %lu): refusing to arm\n",
                fault_names[ctrl.sup.fault], fa_joint_reason_name(ctrl.tables.reason),
                (unsigned long)ctrl.tables.reason_id);
    }
    if (o.lockstep && ctrl.period_us != 0u) {
        timer_fd = watchdog_timer(ctrl.watchdog_us);
        if (timer_fd < 0) {
            fprintf(stderr, "flexarm-serial: timerfd: %s\n", strerror(errno));
            return 1;
        }
    }
    rc = o.lockstep ? run_lockstep(&o) : run_clock(&o);
    final = ctrl.sup;
    fa_sarm_halt(&ctrl);
    fa_socketcan_close(&can_port);
    if (timer_fd >= 0) close(timer_fd);
    if (!o.quiet || rc != 0) {
        printf("flexarm-serial: steps=%lu joints=%lu state=%s fault=%s deadline_misses=%lu "
               "rejected=%lu,%lu,%lu,%lu watchdog_trips=%lu stream=%s tables=%s signal=%d\n",
               steps_run, (unsigned long)ctrl.n, state_names[final.state], fault_names[final.fault],
               (unsigned long)ctrl.deadline_misses, (unsigned long)ctrl.rejected_dlc,
               (unsigned long)ctrl.rejected_id, (unsigned long)ctrl.rejected_stale,
               (unsigned long)ctrl.rejected_state, (unsigned long)ctrl.watchdog_trips,
               ctrl.nominal ? "nominal" : "corrected", o.fixture ? "fixture" : "host", (int)stop_signal);
    }
    return rc;
}
