/* flexarm-linux: the firmware core on Linux, over SocketCAN or the in-process loopback double.
 *
 *   flexarm-linux (--iface NAME | --loopback) [--lockstep] [--mode ff|loop|both|ident]
 *                 [--steps N] [--tables host|fixture] [--deadline-misses N] [--watchdog-ms N]
 *                 [--loopback-sync-stop N] [--quiet]
 *
 * Clock mode steps on clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) at the tables' period;
 * lockstep mode runs one step per fresh SYNC frame. SIGINT/SIGTERM end the run cleanly: a
 * 0 V COMMAND goes out, the summary line is printed and the exit status is 0.
 *
 * Watchdog (fa_watchdog, outside the step): in clock mode it runs after every wake-up, before
 * the step; in lockstep a timerfd (CLOCK_MONOTONIC) wakes the loop every tenth of the bound,
 * whether frames come or not. Bound: 10 periods in clock mode (10 ms at 1 kHz), 100 ms in
 * lockstep (the host paces the steps), --watchdog-ms sets it; the fault and the 0 V COMMAND
 * follow the last step within 1.1 x the bound. --loopback-sync-stop N (loopback, lockstep):
 * the double sends no SYNC after its N-th, and the run ends when the watchdog has acted. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include "controller.h"
#include "loopback.h"
#include "socketcan.h"
#include "tables.h"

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

/* Real-time hygiene before the first step: lock every mapped page (code, the tables in .rodata)
 * and every future one, and touch a stack reserve, so that no step waits on a page fault. In the
 * SIL VM the executable lives on a 9p mount, where one demand-paged fault is a host round trip.
 * Without the privilege (RLIMIT_MEMLOCK) it says so and runs on. */
static void lock_memory(int quiet)
{
    volatile unsigned char stack[64 * 1024];
    size_t i;
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0 && !quiet) {
        fprintf(stderr, "flexarm-linux: mlockall: %s (steps may wait on page faults)\n", strerror(errno));
    }
    for (i = 0; i < sizeof stack; i += 4096u) stack[i] = 0u;
}

typedef struct {
    const char *iface;
    int loopback, lockstep, fixture, quiet;
    fa_mode_t mode;
    unsigned long steps;           /* 0: no limit */
    long deadline_misses;          /* < 0: the core's default */
    unsigned long watchdog_ms;     /* 0: the mode's default */
    unsigned long sync_stop;       /* loopback lockstep: no SYNC after this many (0: never) */
} options_t;

#define WATCHDOG_LOCKSTEP_US 100000u /* lockstep default bound */

static int usage(const char *msg)
{
    fprintf(stderr, "flexarm-linux: %s\n"
            "usage: flexarm-linux (--iface NAME | --loopback) [--lockstep] [--mode ff|loop|both|ident]\n"
            "                     [--steps N] [--tables host|fixture] [--deadline-misses N]\n"
            "                     [--watchdog-ms N] [--loopback-sync-stop N] [--quiet]\n",
            msg);
    return 2;
}

static int parse(int argc, char **argv, options_t *o)
{
    memset(o, 0, sizeof *o);
    o->mode = FA_MODE_BOTH;
    o->deadline_misses = -1;
    o->fixture = !fa_linux_have_host_tables();
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--loopback") == 0) { o->loopback = 1; continue; }
        if (strcmp(a, "--lockstep") == 0) { o->lockstep = 1; continue; }
        if (strcmp(a, "--quiet") == 0) { o->quiet = 1; continue; }
        if (v == NULL) return usage("option needs a value or is unknown");
        if (strcmp(a, "--iface") == 0) {
            o->iface = v;
        } else if (strcmp(a, "--mode") == 0) {
            if (strcmp(v, "ff") == 0) o->mode = FA_MODE_FEEDFORWARD;
            else if (strcmp(v, "loop") == 0) o->mode = FA_MODE_LOOP;
            else if (strcmp(v, "both") == 0) o->mode = FA_MODE_BOTH;
            else if (strcmp(v, "ident") == 0) o->mode = FA_MODE_IDENT;
            else return usage("--mode is ff, loop, both or ident");
        } else if (strcmp(a, "--steps") == 0) {
            char *end;
            errno = 0;
            o->steps = strtoul(v, &end, 10);
            if (errno != 0 || *end != '\0' || v[0] == '-') return usage("--steps needs a count");
        } else if (strcmp(a, "--deadline-misses") == 0) {
            char *end;
            errno = 0;
            o->deadline_misses = strtol(v, &end, 10);
            if (errno != 0 || *end != '\0' || o->deadline_misses < 0) {
                return usage("--deadline-misses needs a count (0: never fault)");
            }
        } else if (strcmp(a, "--watchdog-ms") == 0 || strcmp(a, "--loopback-sync-stop") == 0) {
            char *end;
            unsigned long n;
            errno = 0;
            n = strtoul(v, &end, 10);
            if (errno != 0 || *end != '\0' || v[0] == '-' || n == 0u || n > 600000u) {
                return usage("--watchdog-ms and --loopback-sync-stop need a count in 1..600000");
            }
            if (a[2] == 'w') o->watchdog_ms = n;
            else o->sync_stop = n;
        } else if (strcmp(a, "--tables") == 0) {
            if (strcmp(v, "fixture") == 0) o->fixture = 1;
            else if (strcmp(v, "host") == 0 && fa_linux_have_host_tables()) o->fixture = 0;
            else return usage("--tables is host (when tables/ was linked) or fixture");
        } else {
            return usage("unknown option");
        }
        ++i;
    }
    if ((o->iface == NULL) == !o->loopback) return usage("give exactly one of --iface, --loopback");
    if (o->sync_stop != 0u && !(o->loopback && o->lockstep)) {
        return usage("--loopback-sync-stop needs --loopback --lockstep");
    }
    return 0;
}

static const char *const state_names[] = {"boot", "idle", "armed", "running", "done", "fault"};
static const char *const fault_names[] = {"none", "table_crc", "table_schema", "sensor_timeout",
                                          "sensor_range", "divergence", "deadline", "nonfinite",
                                          "watchdog"};

typedef struct {
    fa_ctrl_t ctrl;
    fa_loopback_t lb;
    fa_socketcan_t can;
    options_t opt;
    unsigned long steps;
    float max_err; /* loopback: max |y - y_d - corr| of the plant double while driving */
    int timer_fd;  /* lockstep: the watchdog's timerfd (-1: none) */
    double watchdog_ms; /* last step to the watchdog's action (< 0: it never acted) */
} app_t;

static app_t app;

/* One control step, and its bookkeeping. */
static void step(app_t *a, uint64_t release)
{
    fa_step(&a->ctrl, release);
    a->steps++;
    if (a->opt.loopback && fa_sup_driving(&a->ctrl.sup)) {
        float e = fa_loopback_output(&a->lb) - a->ctrl.ref.y - a->ctrl.ref.corr;
        e = e < 0.0f ? -e : e;
        if (e > a->max_err) a->max_err = e;
    }
}

static int done(const app_t *a)
{
    if (a->opt.sync_stop != 0u && a->ctrl.watchdog_trips > 0u) return 1;
    return stop_signal != 0 || (a->opt.steps != 0u && a->steps >= a->opt.steps);
}

/* The watchdog, outside the step: on the port clock now. */
static void watchdog(app_t *a)
{
    uint64_t now = now_us(NULL), last = a->ctrl.last_step_us;
    if (fa_watchdog(&a->ctrl, now) && a->watchdog_ms < 0.0) a->watchdog_ms = (double)(now - last) * 1e-3;
}

/* A timerfd every tenth of the watchdog bound (at least 100 us): wakes the lockstep loop. */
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

/* Lockstep wait: a frame on the socket (fd >= 0), a watchdog tick, or 100 ms; 1 when a frame
 * may be there. The watchdog runs after every wake-up. */
static int wait_frames(app_t *a, int can_fd)
{
    struct pollfd p[2];
    nfds_t n = 0;
    int frame = 0;
    uint64_t ticks;
    if (can_fd >= 0) {
        p[n].fd = can_fd; p[n].events = POLLIN; p[n].revents = 0; n++;
    }
    if (a->timer_fd >= 0) {
        p[n].fd = a->timer_fd; p[n].events = POLLIN; p[n].revents = 0; n++;
    }
    if (poll(p, n, 100) > 0) {
        for (nfds_t i = 0; i < n; ++i) {
            if (!(p[i].revents & POLLIN)) continue;
            if (p[i].fd == a->timer_fd) {
                if (read(a->timer_fd, &ticks, sizeof ticks) < 0) ticks = 0u;
            } else {
                frame = 1;
            }
        }
    }
    watchdog(a);
    return frame;
}

static int run_lockstep(app_t *a)
{
    fa_frame_t f;
    while (!done(a)) {
        if (a->opt.loopback) {
            /* the double stops sending SYNC after sync_stop: from then on only its sensors,
             * once per watchdog tick */
            if (a->opt.sync_stop != 0u && a->lb.host_step >= a->opt.sync_stop) (void)wait_frames(a, -1);
            fa_loopback_host_tick(&a->lb, 1);
        } else if (!wait_frames(a, a->can.fd)) {
            continue; /* timeout, watchdog tick or signal: check the stop conditions */
        }
        for (;;) {
            int got = a->ctrl.port.recv(a->ctrl.port.user, &f);
            if (got < 0) return 1;
            if (got == 0) break;
            if (fa_on_frame(&a->ctrl, &f)) {
                step(a, now_us(NULL));
                if (done(a)) break;
            }
        }
    }
    return 0;
}

static int run_clock(app_t *a)
{
    uint64_t period_ns = (uint64_t)a->ctrl.period_us * 1000u;
    struct timespec next;
    if (period_ns == 0u) period_ns = 1000000u; /* tables failed: keep reporting at 1 kHz */
    clock_gettime(CLOCK_MONOTONIC, &next);
    while (!done(a)) {
        uint64_t release;
        next.tv_nsec += (long)period_ns;
        while (next.tv_nsec >= 1000000000L) { next.tv_nsec -= 1000000000L; next.tv_sec++; }
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR) {
            if (stop_signal) return 0;
        }
        release = (uint64_t)next.tv_sec * 1000000u + (uint64_t)next.tv_nsec / 1000u;
        if (now_us(NULL) > release + 10u * (period_ns / 1000u)) {
            clock_gettime(CLOCK_MONOTONIC, &next); /* far behind (suspended): re-anchor */
        }
        if (a->opt.loopback) fa_loopback_host_tick(&a->lb, 0);
        watchdog(a); /* a wake-up later than the bound (the process was stalled): fault first */
        (void)fa_poll(&a->ctrl, 64u);
        step(a, release);
    }
    return 0;
}

int main(int argc, char **argv)
{
    app_t *a = &app;
    const fa_table_t *const *tables;
    uint32_t count;
    fa_port_t port;
    struct sigaction sa;
    uint64_t t0;
    double wall;
    fa_supervisor_t final;
    int rc;

    if (parse(argc, argv, &a->opt) != 0) return 2;
    lock_memory(a->opt.quiet);
    tables = fa_linux_tables(a->opt.fixture, &count);

    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: blocking calls return EINTR */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    port.now_us = now_us;
    if (a->opt.loopback) {
        port.user = &a->lb;
        port.send = fa_loopback_send;
        port.recv = fa_loopback_recv;
    } else {
        if (fa_socketcan_open(&a->can, a->opt.iface) != 0) {
            fprintf(stderr, "flexarm-linux: cannot open CAN interface %s: %s\n", a->opt.iface,
                    strerror(errno));
            return 1;
        }
        port.user = &a->can;
        port.send = fa_socketcan_send;
        port.recv = fa_socketcan_recv;
    }
    fa_init(&a->ctrl, &port, tables, count, a->opt.lockstep);
    (void)fa_set_mode(&a->ctrl, a->opt.mode);
    if (a->opt.deadline_misses >= 0) a->ctrl.deadline_misses_max = (uint32_t)a->opt.deadline_misses;
    if (a->opt.watchdog_ms != 0u) a->ctrl.watchdog_us = (uint64_t)a->opt.watchdog_ms * 1000u;
    else if (a->opt.lockstep) a->ctrl.watchdog_us = WATCHDOG_LOCKSTEP_US;
    a->watchdog_ms = -1.0;
    a->timer_fd = a->opt.lockstep && a->ctrl.period_us != 0u ? watchdog_timer(a->ctrl.watchdog_us) : -1;
    if (a->opt.lockstep && a->ctrl.period_us != 0u && a->timer_fd < 0) {
        fprintf(stderr, "flexarm-linux: timerfd: %s\n", strerror(errno));
        return 1;
    }
    if (a->ctrl.sup.state == FA_STATE_FAULT) {
        fprintf(stderr, "flexarm-linux: table check failed (%s: %s, table id %lu): refusing to arm\n",
                fault_names[a->ctrl.sup.fault], fa_table_reason_name(a->ctrl.tables.reason),
                (unsigned long)a->ctrl.tables.reason_id);
    }
    if (a->opt.loopback) {
        if (a->ctrl.model == NULL) {
            fprintf(stderr, "flexarm-linux: the loopback double needs valid tables\n");
            return 1;
        }
        fa_loopback_init(&a->lb, &a->ctrl.tables, a->opt.mode);
        a->lb.sync_stop = (uint32_t)a->opt.sync_stop;
    }

    t0 = now_us(NULL);
    rc = a->opt.lockstep ? run_lockstep(a) : run_clock(a);
    wall = (double)(now_us(NULL) - t0) * 1e-6;
    final = a->ctrl.sup;
    if (a->opt.loopback) fa_loopback_read(&a->lb); /* the double reads the last frames */
    fa_halt(&a->ctrl);
    if (!a->opt.loopback) fa_socketcan_close(&a->can);
    if (a->timer_fd >= 0) close(a->timer_fd);
    if (!a->opt.quiet || rc != 0) {
        printf("flexarm-linux: steps=%lu wall_s=%.3f steps_per_s=%.0f state=%s fault=%s "
               "deadline_misses=%lu rejected=%lu,%lu,%lu,%lu max_track_err_m=%.3e signal=%d "
               "tables=%s watchdog_ms=%.3f watchdog_bound_ms=%.3f loopback_volts=%.3f\n",
               a->steps, wall, wall > 0.0 ? (double)a->steps / wall : 0.0,
               state_names[final.state], fault_names[final.fault],
               (unsigned long)a->ctrl.deadline_misses, (unsigned long)a->ctrl.rejected_dlc,
               (unsigned long)a->ctrl.rejected_id, (unsigned long)a->ctrl.rejected_stale,
               (unsigned long)a->ctrl.rejected_state, (double)a->max_err, (int)stop_signal,
               a->opt.fixture ? "fixture" : "host", a->watchdog_ms,
               (double)a->ctrl.watchdog_us * 1e-3, a->opt.loopback ? (double)a->lb.volts : 0.0);
    }
    return rc;
}
