/* flexarm-plant-node: the SIL plant node's lockstep run in C (host tooling, not firmware).
 *
 *   flexarm-plant-node --iface NAME --in PLAN.bin --out RECORDS.bin [--log FRAMES.log]
 *   flexarm-plant-node --stepper PLANT.bin --volts VOLTS.bin --out OUT.bin     (no bus)
 *
 * The Python node (host/flexarm/sil/plant_node.py, sil/arm.py SilArm) stays the reference: it
 * does the hand-shake, then writes PLAN.bin (host/flexarm/sil/fast_node.py) with everything
 * this program executes: the node's part (the SENSORS signal limits, scales and invalid codes
 * from the DBC, the protocol counters to continue from, the drop mask and stop step) and the
 * plant's (plant_step.h: the exact-ZOH systems of the arm and the rig's effects, the tip loads
 * per step, the sensor noise drawn from the seeded generator in the order SilArm.sensors draws
 * it). This program then does what harness._run_lockstep and PlantNode.lockstep do (START until
 * RUNNING, one lockstep per control step until the task or a fault ends, then STOP and one still
 * step), with the frames packed by the codec cantools generates from firmware/protocol/flexarm.dbc,
 * and writes one record per step and every frame it received, which the Python side turns into
 * the same Run and report.
 *
 * --stepper runs the plant alone on a volts sequence (one reading before each step), from a
 * plant plan alone: the test that ties the C plant to SilArm without a bus, and its timing. */
#define _DEFAULT_SOURCE /* struct ifreq */
#include <errno.h>
#include <math.h>
#include <net/if.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

#include "flexarm.h"
#include "plant_step.h"

#define PLAN_MAGIC "FAPN"
#define PLAN_VERSION 2u

/* ---- plan ------------------------------------------------------------------------------ */

enum { /* i32 header words after magic and version, in fast_node.py's order */
    H_NSTEPS, H_NDROP, H_STOP_AT, H_SENSOR_SEQ, H_SYNC_STEP, H_CONTROL_SEQ, H_HANDSHAKE_MAX,
    H_AFTER_FAULT, H_SILENT_MAX, H_ENC_INVALID, H_STRAIN_INVALID, H_FORCE_INVALID,
    H_MOMENT_INVALID, H_COUNT
};
enum { /* f64 header values */
    D_TIMEOUT, D_STRAIN_PER_UNIT, D_VOLTS, D_ENC_LO, D_ENC_HI, D_STRAIN_LO, D_STRAIN_HI,
    D_FORCE_LO, D_FORCE_HI, D_FORCE_SCALE, D_FORCE_OFFSET, D_MOMENT_LO, D_MOMENT_HI,
    D_MOMENT_SCALE, D_MOMENT_OFFSET, D_VOLT_SCALE, D_VOLT_OFFSET, D_COUNT
};

/* The node's plan: its header, the plant's plan (plant_step.h), the drop mask. */
typedef struct {
    int32_t h[H_COUNT];
    double d[D_COUNT];
    uint32_t nsteps, ndrop;
    sil_plant_t plant;
    uint8_t *drop;
} plan_t;

static void die(const char *what)
{
    fprintf(stderr, "flexarm-plant-node: %s%s%s\n", what, errno ? ": " : "", errno ? strerror(errno) : "");
    exit(2);
}

static void *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    char *buf;
    long n;
    if (f == NULL) die("cannot open the plan");
    if (fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) die("cannot size the plan");
    buf = malloc((size_t)n + 1u);
    if (buf == NULL || fread(buf, 1, (size_t)n, f) != (size_t)n) die("cannot read the plan");
    fclose(f);
    *len = (size_t)n;
    return buf;
}

static void take(void *dst, const char **p, const char *end, size_t n)
{
    if ((size_t)(end - *p) < n) {
        errno = 0;
        die("plan too short");
    }
    memcpy(dst, *p, n);
    *p += n;
}

static void load_plan(plan_t *pl, const char *path)
{
    size_t len, used;
    const char *buf = slurp(path, &len), *p = buf, *end = buf + len, *why;
    char magic[4];
    uint32_t version;
    take(magic, &p, end, 4);
    take(&version, &p, end, 4);
    errno = 0;
    if (memcmp(magic, PLAN_MAGIC, 4) != 0 || version != PLAN_VERSION) die("not a plan of this version");
    take(pl->h, &p, end, sizeof pl->h);
    take(pl->d, &p, end, sizeof pl->d);
    pl->nsteps = (uint32_t)pl->h[H_NSTEPS];
    pl->ndrop = (uint32_t)pl->h[H_NDROP];
    used = sil_plant_load(&pl->plant, p, (size_t)(end - p), &why);
    errno = 0;
    if (used == 0) die(strcmp(why, "plant plan too short") == 0 ? "plan too short" : why);
    p += used;
    pl->drop = malloc(pl->ndrop + 1u);
    if (pl->drop == NULL) die("out of memory");
    take(pl->drop, &p, end, pl->ndrop);
    if (p != end) die("plan too long");
    free((void *)buf);
}

static void free_plan(plan_t *pl)
{
    sil_plant_free(&pl->plant);
    free(pl->drop);
}

/* One reading of the plant (SilArm.sensors), or the end of the run when the plan's noise is. */
static void plant_sensors(sil_plant_t *pt, sil_reading_t *rd)
{
    if (sil_plant_read(pt, rd) != 0) {
        errno = 0;
        die("out of pre-drawn sensor noise (the plan is too short for this run)");
    }
}

/* ---- bus --------------------------------------------------------------------------------- */

typedef struct {
    uint32_t id;    /* can_id with its flag bits */
    /* pad: explicit, so the layout is the same on every compiler (never read) */
    uint8_t dlc, dir, pad[2]; /* cppcheck-suppress unusedStructMember */
    uint8_t data[8];
    double t;       /* CLOCK_REALTIME, s */
} logged_t;         /* 24 bytes; fast_node.FRAME dtype */

typedef struct {
    int fd;
    const char *iface;
    logged_t *log;
    size_t nlog, caplog;
    size_t nrx;
} bus_t;

static double now_s(clockid_t c)
{
    struct timespec ts;
    clock_gettime(c, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* t: the frame's time on the bus (CLOCK_REALTIME, s): the socket's receive time stamp for a
 * received frame, the time `send` returned for a sent one (one vCPU, the firmware at the same
 * SCHED_FIFO priority: nothing answers before the node waits). */
static void log_frame(bus_t *b, const struct can_frame *cf, uint8_t dir, double t)
{
    logged_t *e;
    if (b->nlog == b->caplog) {
        b->caplog = b->caplog ? 2u * b->caplog : 65536u;
        b->log = realloc(b->log, b->caplog * sizeof *b->log);
        if (b->log == NULL) die("out of memory");
    }
    e = &b->log[b->nlog++];
    memset(e, 0, sizeof *e);
    e->id = cf->can_id;
    e->dlc = cf->can_dlc;
    e->dir = dir;
    memcpy(e->data, cf->data, cf->can_dlc > 8u ? 8u : cf->can_dlc);
    e->t = t;
    if (dir == 0u) b->nrx++;
}

static void bus_open(bus_t *b, const char *ifname)
{
    struct ifreq ifr;
    struct sockaddr_can addr;
    memset(b, 0, sizeof *b);
    b->iface = ifname;
    if (strlen(ifname) >= sizeof ifr.ifr_name) die("interface name too long");
    b->fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (b->fd < 0) die("socket");
    memset(&ifr, 0, sizeof ifr);
    memcpy(ifr.ifr_name, ifname, strlen(ifname));
    if (ioctl(b->fd, SIOCGIFINDEX, &ifr) < 0) die("no such CAN interface");
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(b->fd, (struct sockaddr *)&addr, sizeof addr) < 0) die("bind");
    {
        const int on = 1;
        if (setsockopt(b->fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) < 0) die("SO_TIMESTAMPNS");
    }
}

static void bus_send(bus_t *b, uint32_t id, const uint8_t *data, uint8_t dlc)
{
    struct can_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = id;
    cf.can_dlc = dlc;
    memcpy(cf.data, data, dlc);
    if (send(b->fd, &cf, sizeof cf, 0) != (ssize_t)sizeof cf) die("send");
    log_frame(b, &cf, 1u, now_s(CLOCK_REALTIME));
}

/* One frame, waiting at most until `deadline` (CLOCK_MONOTONIC, s). 1 got one, 0 timeout. */
static int bus_recv(bus_t *b, struct can_frame *cf, double deadline)
{
    for (;;) {
        union {
            char buf[CMSG_SPACE(sizeof(struct timespec))];
            struct cmsghdr align;
        } ctl;
        struct iovec iov;
        struct msghdr mh;
        ssize_t n;
        iov.iov_base = cf;
        iov.iov_len = sizeof *cf;
        memset(&mh, 0, sizeof mh);
        mh.msg_iov = &iov;
        mh.msg_iovlen = 1;
        mh.msg_control = ctl.buf;
        mh.msg_controllen = sizeof ctl.buf;
        n = recvmsg(b->fd, &mh, MSG_DONTWAIT);
        if (n == (ssize_t)sizeof *cf) {
            double t = now_s(CLOCK_REALTIME);
            for (struct cmsghdr *c = CMSG_FIRSTHDR(&mh); c != NULL; c = CMSG_NXTHDR(&mh, c)) {
                if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_TIMESTAMPNS) {
                    struct timespec ts;
                    memcpy(&ts, CMSG_DATA(c), sizeof ts);
                    t = (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
                }
            }
            log_frame(b, cf, 0u, t);
            return 1;
        }
        if (n >= 0) continue; /* not a classic frame */
        if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) die("recv");
        {
            double left = deadline - now_s(CLOCK_MONOTONIC);
            struct pollfd p;
            int ms;
            if (left <= 0.0) return 0;
            ms = (int)ceil(left * 1e3);
            p.fd = b->fd;
            p.events = POLLIN;
            p.revents = 0;
            if (poll(&p, 1, ms) < 0 && errno != EINTR) die("poll");
        }
    }
}

/* ---- the node (PlantNode) ------------------------------------------------------------------ */

typedef struct {
    int32_t k;
    uint32_t flags;        /* F_* */
    double tip, base, y;   /* truth before the step */
    int32_t encoder_counts;
    uint32_t nrx;          /* frames received when the step ended (replay order) */
    double root_strain, tip_force, tip_moment;
    double volts;
    uint8_t command[8], status[8];
} record_t;                /* 88 bytes; fast_node.RECORD dtype */

enum { F_READING = 1, F_SENT = 2, F_COMMAND = 4, F_STATUS = 8 };

typedef struct {
    plan_t *pl;
    sil_plant_t *plant;
    bus_t bus;
    uint32_t sensor_seq, sync_step, control_seq;
    double volts;
    uint32_t steps, commands_missing, status_missing, sensors_dropped;
    record_t *rec;
    size_t nrec, caprec;
    double loop_s; /* CLOCK_MONOTONIC from RUNNING to the end of the task (Run.wall_s) */
} node_t;

static int64_t sensor_raw(double v, double lo, double hi, double offset, double scale, int32_t invalid)
{
    /* Codec._raw_or_invalid, then cantools' scaled -> raw (round half to even) */
    if (lo <= v && v <= hi) return (int64_t)nearbyint((v - offset) / scale);
    return invalid;
}

static void send_sensors(node_t *nd, const sil_reading_t *rd) /* rd NULL: dropped */
{
    const double *d = nd->pl->d;
    const int32_t *h = nd->pl->h;
    struct flexarm_sensors_t s;
    uint8_t buf[8];
    nd->sensor_seq = (nd->sensor_seq + 1u) % 256u;
    if (rd == NULL) {
        nd->sensors_dropped++;
        return;
    }
    s.encoder_counts = (int32_t)sensor_raw((double)rd->encoder_counts, d[D_ENC_LO], d[D_ENC_HI], 0.0, 1.0,
                                           h[H_ENC_INVALID]);
    s.root_strain_raw = (int16_t)sensor_raw(nearbyint(rd->root_strain / d[D_STRAIN_PER_UNIT]), d[D_STRAIN_LO],
                                            d[D_STRAIN_HI], 0.0, 1.0, h[H_STRAIN_INVALID]);
    s.tip_force = (int16_t)sensor_raw(rd->tip_force, d[D_FORCE_LO], d[D_FORCE_HI], d[D_FORCE_OFFSET],
                                      d[D_FORCE_SCALE], h[H_FORCE_INVALID]);
    s.tip_moment = (int16_t)sensor_raw(rd->tip_moment, d[D_MOMENT_LO], d[D_MOMENT_HI], d[D_MOMENT_OFFSET],
                                       d[D_MOMENT_SCALE], h[H_MOMENT_INVALID]);
    s.sensor_seq = (uint8_t)nd->sensor_seq;
    if (flexarm_sensors_pack(buf, &s, sizeof buf) != FLEXARM_SENSORS_LENGTH) die("SENSORS pack");
    bus_send(&nd->bus, FLEXARM_SENSORS_FRAME_ID, buf, FLEXARM_SENSORS_LENGTH);
}

static void send_sync(node_t *nd)
{
    struct flexarm_sync_t s;
    uint8_t buf[8];
    nd->sync_step++;
    s.sync_step = nd->sync_step;
    if (flexarm_sync_pack(buf, &s, sizeof buf) != FLEXARM_SYNC_LENGTH) die("SYNC pack");
    bus_send(&nd->bus, FLEXARM_SYNC_FRAME_ID, buf, FLEXARM_SYNC_LENGTH);
}

static void send_control(node_t *nd, uint8_t request)
{
    struct flexarm_control_t c;
    uint8_t buf[8];
    nd->control_seq = (nd->control_seq + 1u) % 256u;
    c.request = request;
    c.control_mode = FLEXARM_CONTROL_CONTROL_MODE_UNCHANGED_CHOICE;
    c.control_seq = (uint8_t)nd->control_seq;
    if (flexarm_control_pack(buf, &c, sizeof buf) != FLEXARM_CONTROL_LENGTH) die("CONTROL pack");
    bus_send(&nd->bus, FLEXARM_CONTROL_FRAME_ID, buf, FLEXARM_CONTROL_LENGTH);
}

/* PlantNode.wait_reply: this step's COMMAND and STATUS, or the timeout. Sets F_COMMAND/F_STATUS
 * and copies the payloads into r; counts the missing ones when `count`. */
static void wait_reply(node_t *nd, record_t *r, int count)
{
    const double deadline = now_s(CLOCK_MONOTONIC) + nd->pl->d[D_TIMEOUT];
    struct can_frame cf;
    while ((r->flags & (F_COMMAND | F_STATUS)) != (F_COMMAND | F_STATUS)) {
        if (!bus_recv(&nd->bus, &cf, deadline)) break;
        if (cf.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) continue; /* rejected */
        if (cf.can_id == FLEXARM_COMMAND_FRAME_ID && cf.can_dlc == FLEXARM_COMMAND_LENGTH) {
            memcpy(r->command, cf.data, 8);
            r->flags |= F_COMMAND;
        } else if (cf.can_id == FLEXARM_STATUS_FRAME_ID && cf.can_dlc == FLEXARM_STATUS_LENGTH) {
            memcpy(r->status, cf.data, 8);
            r->flags |= F_STATUS;
        }
    }
    if (count && !(r->flags & F_COMMAND)) nd->commands_missing++;
    if (count && !(r->flags & F_STATUS)) nd->status_missing++;
    if (r->flags & F_COMMAND) {
        struct flexarm_command_t c;
        if (flexarm_command_unpack(&c, r->command, 8) != 0) die("COMMAND unpack");
        nd->volts = (double)c.armature_voltage * nd->pl->d[D_VOLT_SCALE] + nd->pl->d[D_VOLT_OFFSET];
    }
    r->volts = nd->volts;
}

static int status_state(const record_t *r)
{
    struct flexarm_status_t s;
    if (!(r->flags & F_STATUS)) return -1;
    if (flexarm_status_unpack(&s, r->status, 8) != 0) die("STATUS unpack");
    return s.state;
}

/* One step: truth, a reading (unless stopped), SENSORS (unless dropped), SYNC, the reply, and
 * the plant stepped over the period when `advance` (PlantNode.lockstep and the START loop). */
static void lockstep(node_t *nd, record_t *r, int32_t k, int drop, int advance, int stopped, int count)
{
    sil_reading_t rd;
    memset(r, 0, sizeof *r);
    r->k = k;
    r->tip = nd->plant->y[SIL_TIP];
    r->base = nd->plant->y[SIL_BASE];
    r->y = nd->plant->y[SIL_POINT];
    if (!stopped) {
        plant_sensors(nd->plant, &rd);
        r->flags |= F_READING;
        r->encoder_counts = rd.encoder_counts;
        r->root_strain = rd.root_strain;
        r->tip_force = rd.tip_force;
        r->tip_moment = rd.tip_moment;
        send_sensors(nd, drop ? NULL : &rd);
        if (!drop) r->flags |= F_SENT;
    }
    send_sync(nd);
    wait_reply(nd, r, count);
    if (advance && !stopped) sil_plant_step(nd->plant, nd->volts);
    r->nrx = (uint32_t)nd->bus.nrx;
}

static record_t *new_record(node_t *nd)
{
    if (nd->nrec == nd->caprec) {
        nd->caprec = nd->caprec ? 2u * nd->caprec : 4096u;
        nd->rec = realloc(nd->rec, nd->caprec * sizeof *nd->rec);
        if (nd->rec == NULL) die("out of memory");
    }
    return &nd->rec[nd->nrec++];
}

enum { END_OK = 0, END_START = 1, END_SILENT = 2 };

/* harness._run_lockstep + _observe; returns END_*, *err_step the first silent step. */
static int run(node_t *nd, int32_t *err_step)
{
    const plan_t *pl = nd->pl;
    const int32_t stop_at = pl->h[H_STOP_AT], n_steps = (int32_t)pl->nsteps;
    const int32_t after_fault = pl->h[H_AFTER_FAULT], silent_max = pl->h[H_SILENT_MAX];
    int32_t fault_step = -1, k, silent = 0;
    record_t scratch, *r = NULL;
    int started = 0;
    send_control(nd, FLEXARM_CONTROL_REQUEST_START_CHOICE);
    for (int32_t i = 0; i < pl->h[H_HANDSHAKE_MAX]; ++i) {
        int st;
        lockstep(nd, &scratch, 0, 0, 0, 0, 0);
        st = status_state(&scratch);
        if (st == FLEXARM_STATUS_STATE_RUNNING_CHOICE || st == FLEXARM_STATUS_STATE_FAULT_CHOICE) {
            sil_plant_step(nd->plant, nd->volts);
            r = new_record(nd);
            *r = scratch;
            r->flags |= F_SENT;
            started = 1;
            break;
        }
    }
    if (!started) return END_START;
    nd->loop_s = now_s(CLOCK_MONOTONIC);
    k = 0;
    for (;;) { /* run.observe(record k) */
        if (status_state(r) == FLEXARM_STATUS_STATE_FAULT_CHOICE && fault_step < 0) fault_step = r->k;
        const int over = fault_step >= 0 ? r->k - fault_step >= after_fault : r->k >= n_steps - 1;
        if (k > 0) {
            silent = (r->flags & F_COMMAND) ? 0 : silent + 1;
            if (silent >= silent_max) {
                *err_step = k - silent + 1;
                nd->loop_s = now_s(CLOCK_MONOTONIC) - nd->loop_s;
                return END_SILENT;
            }
        }
        if (over) {
            nd->loop_s = now_s(CLOCK_MONOTONIC) - nd->loop_s;
            return END_OK;
        }
        ++k;
        {
            const int stopped = stop_at >= 0 && k >= stop_at;
            const int drop = (uint32_t)k < pl->ndrop ? pl->drop[k] != 0u : 0;
            r = new_record(nd);
            lockstep(nd, r, k, drop, 1, stopped, 1);
            nd->steps++;
        }
    }
}

static void write_outputs(const node_t *nd, const char *out, int end, int32_t err_step)
{
    FILE *f = fopen(out, "wb");
    uint32_t head[12];
    if (f == NULL) die("cannot write the records");
    head[0] = (uint32_t)end;
    head[1] = (uint32_t)err_step;
    head[2] = (uint32_t)nd->nrec;
    head[3] = (uint32_t)nd->bus.nlog;
    head[4] = nd->steps;
    head[5] = nd->commands_missing;
    head[6] = nd->status_missing;
    head[7] = nd->sensors_dropped;
    head[8] = nd->sensor_seq;
    head[9] = nd->sync_step;
    head[10] = nd->control_seq;
    head[11] = nd->plant->draws;
    if (fwrite("FAPR", 1, 4, f) != 4 || fwrite(head, sizeof head, 1, f) != 1 || fwrite(&nd->loop_s, sizeof nd->loop_s, 1, f) != 1 ||
        fwrite(&nd->volts, sizeof nd->volts, 1, f) != 1 ||
        (nd->nrec && fwrite(nd->rec, sizeof *nd->rec, nd->nrec, f) != nd->nrec) ||
        (nd->bus.nlog && fwrite(nd->bus.log, sizeof *nd->bus.log, nd->bus.nlog, f) != nd->bus.nlog) ||
        fclose(f) != 0) {
        die("cannot write the records");
    }
}

static const logged_t *sort_base;

static int by_bus_time(const void *a, const void *b)
{
    const size_t i = *(const size_t *)a, j = *(const size_t *)b;
    const double ti = sort_base[i].t, tj = sort_base[j].t;
    if (ti != tj) return ti < tj ? -1 : 1;
    return i < j ? -1 : (i > j); /* stable */
}

/* Every frame the node sent or received, in candump's log format (`candump -L`), in bus order
 * (by time stamp: the node reads a frame that came in after its step's reply one step late). */
static void write_log(const bus_t *b, const char *path)
{
    FILE *f = fopen(path, "w");
    static char buf[1 << 20];
    size_t *order = malloc(b->nlog * sizeof *order + 1u);
    if (f == NULL) die("cannot write the frame log");
    if (order == NULL) die("out of memory");
    for (size_t i = 0; i < b->nlog; ++i) order[i] = i;
    sort_base = b->log;
    qsort(order, b->nlog, sizeof *order, by_bus_time);
    setvbuf(f, buf, _IOFBF, sizeof buf);
    for (size_t i = 0; i < b->nlog; ++i) {
        const logged_t *e = &b->log[order[i]];
        const double s = floor(e->t);
        fprintf(f, "(%010.0f.%06ld) %s %03X#", s, (long)((e->t - s) * 1e6), b->iface,
                (unsigned)(e->id & CAN_SFF_MASK));
        for (unsigned j = 0; j < e->dlc && j < 8u; ++j) fprintf(f, "%02X", e->data[j]);
        fputc('\n', f);
    }
    if (fclose(f) != 0) die("cannot write the frame log");
    free(order);
}

static double cpu_s(void) /* this process's CPU time: what the steps cost, whatever else runs */
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* --stepper: per volts value one reading, then one step; rows of the readings and the outputs
 * after the step. The steps' CPU time (not wall time: the machine may be shared) goes to stderr
 * (bench_plant reads it). */
static int stepper_main(const char *plan_path, const char *volts_path, const char *out_path)
{
    sil_plant_t pt;
    size_t len, plen;
    double *v = slurp(volts_path, &len);
    const char *why, *buf = slurp(plan_path, &plen);
    const size_t nv = len / sizeof *v;
    double *rows = malloc(nv * (4u + SIL_NOUT) * sizeof *rows + 1u), t0, t1;
    FILE *f = fopen(out_path, "wb");
    errno = 0;
    if (sil_plant_load(&pt, buf, plen, &why) != plen) die(why ? why : "plan too long");
    if (f == NULL || rows == NULL) die("cannot write the stepper output");
    t0 = cpu_s();
    for (size_t i = 0; i < nv; ++i) {
        sil_reading_t rd;
        double *row = rows + i * (4u + SIL_NOUT);
        plant_sensors(&pt, &rd);
        row[0] = (double)rd.encoder_counts;
        row[1] = rd.root_strain;
        row[2] = rd.tip_force;
        row[3] = rd.tip_moment;
        sil_plant_step(&pt, v[i]);
        memcpy(row + 4, pt.y, sizeof pt.y);
    }
    t1 = cpu_s();
    fprintf(stderr, "stepper: %zu steps, %.1f ns per step (reading and step)\n", nv, nv ? 1e9 * (t1 - t0) / (double)nv : 0.0);
    if (nv && fwrite(rows, (4u + SIL_NOUT) * sizeof *rows, nv, f) != nv) die("cannot write the stepper output");
    if (fclose(f) != 0) die("cannot write the stepper output");
    sil_plant_free(&pt);
    free(rows);
    free(v);
    free((void *)buf);
    return 0;
}

int main(int argc, char **argv)
{
    const char *iface = NULL, *in = NULL, *out = NULL, *log = NULL, *stepper = NULL, *volts = NULL;
    static plan_t pl;
    static node_t nd;
    record_t stop;
    int end;
    int32_t err_step = -1;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--iface") == 0) iface = argv[i + 1];
        else if (strcmp(argv[i], "--in") == 0) in = argv[i + 1];
        else if (strcmp(argv[i], "--out") == 0) out = argv[i + 1];
        else if (strcmp(argv[i], "--log") == 0) log = argv[i + 1];
        else if (strcmp(argv[i], "--stepper") == 0) stepper = argv[i + 1];
        else if (strcmp(argv[i], "--volts") == 0) volts = argv[i + 1];
        else break;
    }
    if (stepper != NULL && volts != NULL && out != NULL) return stepper_main(stepper, volts, out);
    if (iface == NULL || in == NULL || out == NULL || argc % 2 == 0) {
        fprintf(stderr, "usage: flexarm-plant-node --iface NAME --in PLAN --out RECORDS [--log FRAMES.log]\n"
                        "       flexarm-plant-node --stepper PLAN --volts VOLTS --out OUT\n");
        return 2;
    }
    load_plan(&pl, in);
    nd.pl = &pl;
    nd.plant = &pl.plant;
    nd.sensor_seq = (uint32_t)pl.h[H_SENSOR_SEQ];
    nd.sync_step = (uint32_t)pl.h[H_SYNC_STEP];
    nd.control_seq = (uint32_t)pl.h[H_CONTROL_SEQ];
    nd.volts = pl.d[D_VOLTS];
    bus_open(&nd.bus, iface);
    end = run(&nd, &err_step);
    /* the harness's end of every run: STOP, and one still step (not a record, not counted) */
    send_control(&nd, FLEXARM_CONTROL_REQUEST_STOP_CHOICE);
    lockstep(&nd, &stop, -1, 0, 0, 0, 0);
    nd.steps++;
    write_outputs(&nd, out, end, err_step);
    if (log != NULL) write_log(&nd.bus, log);
    close(nd.bus.fd);
    free_plan(&pl);
    free(nd.rec);
    free(nd.bus.log);
    return 0;
}
