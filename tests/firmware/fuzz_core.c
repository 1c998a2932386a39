/* Coverage-guided fuzz target of the firmware core (libFuzzer; `make fuzz`, a short run in
 * `make test`). One input is a script: a header byte picks the table set and the timing, then
 * operations feed frames into fa_on_frame and fa_poll, run fa_step and fa_watchdog on a clock
 * the input moves, and drive a plant on the MODEL's own discrete model so runs get deep into
 * RUNNING and DONE. The invariants are assertions (abort: a finding):
 *
 *   - a COMMAND is never non-zero outside running/done (after a fault, in every other state);
 *     its code is within the DBC's range (never the -32768 mark) and within the supply;
 *   - consecutive commands of one run move by at most slew x period (+ one count), and the
 *     first of a run starts from 0 V;
 *   - c->volts is finite; STATUS carries the supervisor's state and fault;
 *   - a fault stays latched until an accepted CLEAR_FAULT (which leads to idle);
 *   - the bounds hold: no more than FA_SENSOR_TIMEOUT_STEPS steps without fresh sensors, nor
 *     FA_COMMAND_BOUND_STEPS steps over the command bound, while active; a fa_watchdog call
 *     later than watchdog_us after the last step while driving leaves a fault.
 *
 * Header byte: bits 0-1 table set (0: the committed tables/, 1: fixture N = 1, 2: fixture
 * N = 2, 3: the committed tables corrupted by the next 7 bytes: table, field, flags (CRC
 * taken again, set or flip), value; a data value takes 2 more bytes, its index; the copy is
 * checked inside its region, as on a target);
 * bit 2 lockstep; bit 3 with set 1: the fixture's U_FF stored as Q15; bit 4: the serial-arm
 * controller instead (fuzz_sarm.h: its joint sets, operations and invariants). Operations: one
 * byte op (value % 12) and its operands, until the input ends;
 * see run_op. FA_FUZZ_REPLAY builds a plain main that runs files (for coverage with gcov). */
#include <assert.h>
#include <stdio.h>
#include <stdlib.h>

#include "fixture.h"
#include "finite.h"

#include "../../tables/fa_table_u_ff.c"
#include "../../tables/fa_table_w_b_ref.c"
#include "../../tables/fa_table_y_ref.c"
#include "../../tables/fa_table_correction.c"
#include "../../tables/fa_table_model.c"
#include "../../tables/fa_table_ident.c"
#include "../../tables/fa_tables_index.c"

#define CHECK(cond) do { if (!(cond)) { fprintf(stderr, "fuzz invariant: %s (line %d)\n", #cond, __LINE__); abort(); } } while (0)

/* ---- table sets ---- */

static fx_set_t fixture1, fixture2, fixture_q15;

/* A writable copy of the committed tables, headers and data in one block (the region). */
typedef struct {
    fa_table_t t[FA_TABLE_COUNT];
    float u_ff[FA_TABLE_U_FF_ROWS * FA_TABLE_U_FF_COLS];
    float w_b[FA_TABLE_W_B_REF_ROWS * FA_TABLE_W_B_REF_COLS];
    float y[FA_TABLE_Y_REF_ROWS * FA_TABLE_Y_REF_COLS];
    float corr[FA_TABLE_CORRECTION_ROWS * FA_TABLE_CORRECTION_COLS];
    fa_model_t model;
    float ident[FA_TABLE_IDENT_ROWS * FA_TABLE_IDENT_COLS]; /* room for F32 or Q15 */
} copy_t;

static copy_t copy;
static const fa_table_t *copy_list[FA_TABLE_COUNT];

static size_t data_bytes(const fa_table_t *t)
{
    return (size_t)t->rows * t->cols * (t->format == FA_FORMAT_Q15 ? 2u : 4u);
}

static void copy_tables(void)
{
    void *data[FA_TABLE_COUNT] = {copy.u_ff, copy.w_b, copy.y, copy.corr, &copy.model, copy.ident};
    for (int i = 0; i < FA_TABLE_COUNT; ++i) {
        copy.t[i] = *fa_tables[i];
        memcpy(data[i], fa_tables[i]->data, data_bytes(fa_tables[i]));
        copy.t[i].data = data[i];
        copy_list[i] = &copy.t[i];
    }
}

/* ---- the input ---- */

typedef struct {
    const uint8_t *p;
    size_t n;
} in_t;

static uint8_t byte(in_t *in)
{
    if (in->n == 0u) return 0u;
    in->n--;
    return *in->p++;
}

static uint32_t word(in_t *in)
{
    uint32_t w = byte(in);
    w |= (uint32_t)byte(in) << 8;
    w |= (uint32_t)byte(in) << 16;
    return w | (uint32_t)byte(in) << 24;
}

/* Corrupt the copy: 7 bytes. Fields by number, the data by offset, then optionally the CRC. */
static void corrupt(in_t *in)
{
    uint8_t which = byte(in) % FA_TABLE_COUNT, what = byte(in), flags = byte(in);
    uint32_t value = word(in);
    fa_table_t *t = &copy.t[which];
    switch (what % 13u) {
    case 0: t->magic ^= value; break;
    case 1: t->schema = (uint16_t)value; break;
    case 2: t->format = (uint16_t)value; break;
    case 3: t->id = value % 8u; break;
    case 4: t->rows = (flags & 2u) ? value : t->rows + (value % 64u) - 32u; break;
    case 5: t->cols = value % 5u; break;
    case 6: memcpy(&t->period_s, &value, 4); break;
    case 7: memcpy(&t->t0_s, &value, 4); break;
    case 8: memcpy(&t->scale, &value, 4); break;
    case 9: t->units[value % 16u] ^= (char)(value >> 8); break;
    case 10: t->config_hash[value % 8u] ^= (uint8_t)(value >> 8) | 1u; break;
    case 11: t->data = (const char *)t->data + (int32_t)value % 65536 * 4; break; /* inside or out */
    default: { /* a data value (index: 2 more bytes): set to raw bits (NaN, inf, huge, a supply
                * of 48 V, another period ...) or one byte flipped */
        uint8_t *d;
        size_t n = data_bytes(fa_tables[which]) / 4u;
        size_t at = (size_t)(byte(in) | (byte(in) << 8)) % n * 4u;
        d = (uint8_t *)(uintptr_t)copy_list[which]->data;
        if (flags & 4u) memcpy(d + at, &value, 4); else d[at] ^= (uint8_t)value | 1u;
    } }
    if (flags & 1u) {
        size_t n = data_bytes(t);
        /* take the CRC again only over data inside the copy (the check bounds it anyway) */
        if (t->rows <= FA_TABLE_MAX_ROWS && t->cols <= 3u && (uintptr_t)t->data + n <= (uintptr_t)(&copy + 1)
            && (uintptr_t)t->data >= (uintptr_t)&copy) {
            t->crc32 = fa_table_crc(t, n);
        }
    }
}

/* ---- the port: clock, receive queue, sent frames checked as they leave ---- */

typedef struct {
    fa_ctrl_t c;
    uint64_t now;
    fa_frame_t q[16];
    uint32_t qh, qt;
    uint8_t sensor_seq, control_seq;
    uint32_t sync;
    double x[FA_MODEL_MAX_STATE]; /* plant on the MODEL */
    float volts;                  /* last COMMAND (decoded) */
    int have_prev;                /* previous COMMAND was of this run, driving */
    float prev_volts;
    uint32_t prev_run_step;
    int clear_seen;               /* the current operation delivered a CLEAR_FAULT */
} fz_t;

static fz_t fz;
static unsigned long long frames_total;
static float peak_volts; /* largest |COMMAND| of the input (replay report) */

static int port_send(void *user, const fa_frame_t *f)
{
    fa_ctrl_t *c = &((fz_t *)user)->c;
    if (f->id == FLEXARM_COMMAND_FRAME_ID) {
        int16_t code = (int16_t)(f->data[0] | (f->data[1] << 8));
        float v = (float)code * 0.001f;
        int driving = fa_sup_driving(&c->sup);
        CHECK(f->dlc == FLEXARM_COMMAND_LENGTH);
        CHECK(code != INT16_MIN);
        CHECK(fa_isfinite(c->volts));
        CHECK(v == 0.0f || driving);
        if (c->model != NULL) CHECK(fabsf(v) <= c->model->supply_V + 0.0006f);
        if (v != 0.0f) {
            /* one slew step, plus the codes' rounding: 1 mV each way, 2 mV in FF where the
             * rounding error is carried to the next step (controller.c, carry_rounding) */
            float step = c->model->slew_V_per_s * c->period_s + (c->sup.mode == FA_MODE_FEEDFORWARD ? 0.0021f : 0.0011f);
            uint32_t end = c->sup.mode == FA_MODE_IDENT ? fa_ident_end_step(&c->ident) : c->end_step;
            int consecutive = fz.have_prev && (c->run_step == fz.prev_run_step + 1u
                                               || (c->run_step == fz.prev_run_step && c->run_step >= end));
            if (consecutive) CHECK(fabsf(v - fz.prev_volts) <= step);
            if (c->run_step == 1u) CHECK(fabsf(v) <= step); /* a run starts from 0 V */
        }
        fz.have_prev = driving;
        fz.prev_volts = v;
        fz.prev_run_step = c->run_step;
        fz.volts = v;
        if (fabsf(v) > peak_volts) peak_volts = fabsf(v);
    } else if (f->id == FLEXARM_STATUS_FRAME_ID) {
        struct flexarm_status_t m;
        CHECK(flexarm_status_unpack(&m, f->data, f->dlc) == 0);
        CHECK(m.state == (uint8_t)c->sup.state && m.fault == (uint8_t)c->sup.fault);
    }
    return 0;
}

static int port_recv(void *user, fa_frame_t *f)
{
    fz_t *z = (fz_t *)user;
    if (z->qh == z->qt) return 0;
    *f = z->q[z->qt++ % 16u];
    return 1;
}

static uint64_t port_now(void *user)
{
    return ((fz_t *)user)->now;
}

static void note_clear(const fa_frame_t *f)
{
    if (f->id == FLEXARM_CONTROL_FRAME_ID && f->dlc == FLEXARM_CONTROL_LENGTH && f->data[0] == FA_REQ_CLEAR_FAULT) {
        fz.clear_seen = 1;
    }
}

static int feed(const fa_frame_t *f)
{
    frames_total++;
    note_clear(f);
    return fa_on_frame(&fz.c, f);
}

/* ---- frames ---- */

static void frame(fa_frame_t *f, uint32_t id, uint8_t dlc)
{
    memset(f, 0, sizeof *f);
    f->id = id;
    f->dlc = dlc;
}

static void sensors(fa_frame_t *f, int32_t dx_counts, int16_t force, int16_t moment, int stale, int invalid)
{
    const fa_model_t *m = fz.c.model;
    struct flexarm_sensors_t s;
    double strain = 0.0, counts = 0.0;
    if (m != NULL) {
        for (uint32_t i = 0; i < 2u * fz.c.n; ++i) strain += m->C[FA_MODEL_MAX_STATE + i] * fz.x[i];
        counts = fz.x[0] / m->encoder_m_per_count;
        strain /= m->strain_per_unit;
    }
    counts += dx_counts;
    s.encoder_counts = (int32_t)(counts > 131071.0 ? -131072 : (counts < -131071.0 ? -131072 : lround(counts)));
    s.root_strain_raw = (int16_t)(strain > 8191.0 || strain < -8191.0 || strain != strain ? -8192 : lround(strain));
    s.tip_force = (int16_t)(force % 2048);
    s.tip_moment = (int16_t)(moment % 2048);
    s.sensor_seq = stale ? fz.sensor_seq : ++fz.sensor_seq;
    if (invalid) s.encoder_counts = -131072; /* the sensor's invalid mark */
    frame(f, FLEXARM_SENSORS_FRAME_ID, FLEXARM_SENSORS_LENGTH);
    (void)flexarm_sensors_pack(f->data, &s, sizeof f->data);
}

static void control(fa_frame_t *f, uint8_t req, uint8_t mode, int stale)
{
    struct flexarm_control_t m;
    m.request = req;
    m.control_mode = mode;
    m.control_seq = stale ? fz.control_seq : ++fz.control_seq;
    frame(f, FLEXARM_CONTROL_FRAME_ID, FLEXARM_CONTROL_LENGTH);
    (void)flexarm_control_pack(f->data, &m, sizeof f->data);
}

static void sync_frame(fa_frame_t *f, uint32_t step)
{
    struct flexarm_sync_t m;
    m.sync_step = step;
    frame(f, FLEXARM_SYNC_FRAME_ID, FLEXARM_SYNC_LENGTH);
    (void)flexarm_sync_pack(f->data, &m, sizeof f->data);
}

/* Any frame at all: an id from a list of interesting ones (or raw), any dlc, any payload. */
static void raw(in_t *in, fa_frame_t *f)
{
    static const uint32_t ids[] = {FLEXARM_SYNC_FRAME_ID, FLEXARM_SENSORS_FRAME_ID, FLEXARM_CONTROL_FRAME_ID,
                                   FLEXARM_COMMAND_FRAME_ID, FLEXARM_STATUS_FRAME_ID, 0x000u, 0x7FFu,
                                   FLEXARM_SENSORS_FRAME_ID | FA_FRAME_EXT, FLEXARM_CONTROL_FRAME_ID | FA_FRAME_RTR,
                                   FLEXARM_SYNC_FRAME_ID | FA_FRAME_ERR};
    uint8_t sel = byte(in);
    f->id = sel < 200u ? ids[sel % (sizeof ids / sizeof ids[0])] : word(in);
    f->dlc = byte(in);
    if (sel < 150u) f->dlc %= 9u;
    for (int i = 0; i < 8; ++i) f->data[i] = byte(in);
}

/* ---- plant and steps ---- */

static void plant_step(void)
{
    const fa_model_t *m = fz.c.model;
    double xn[FA_MODEL_MAX_STATE], f;
    uint32_t ns;
    if (m == NULL) return;
    ns = 2u * fz.c.n;
    f = fa_drive_force(m, fz.volts, (float)fz.x[fz.c.n]);
    for (uint32_t i = 0; i < ns; ++i) {
        double acc = m->B[i] * f;
        for (uint32_t j = 0; j < ns; ++j) acc += m->A[i * FA_MODEL_MAX_STATE + j] * fz.x[j];
        xn[i] = acc;
    }
    for (uint32_t i = 0; i < ns; ++i) fz.x[i] = isfinite(xn[i]) && fabs(xn[i]) < 1e6 ? xn[i] : 0.0;
}

/* The bounds every step must keep (checked after the step). */
static void check_bounds(void)
{
    fa_ctrl_t *c = &fz.c;
    CHECK(fa_isfinite(c->volts));
    if (fa_sup_active(&c->sup)) CHECK(c->sensors_missed < FA_SENSOR_TIMEOUT_STEPS);
    if (fa_sup_driving(&c->sup)) CHECK(c->command_over_bound < FA_COMMAND_BOUND_STEPS);
    if (fa_sup_active(&c->sup) && c->deadline_misses_max != 0u) {
        CHECK(c->deadline_consecutive <= c->deadline_misses_max);
    }
    if (c->sup.state != FA_STATE_FAULT) CHECK(c->sup.fault == FA_FAULT_NONE);
    /* IDENT: a step that did not fault had its carriage within the travel bound of the start */
    if (fa_sup_driving(&c->sup) && c->sup.mode == FA_MODE_IDENT) {
        CHECK(fabsf(c->z[0] - c->x_start) <= c->model->ident_travel_max);
        CHECK(c->run_step <= fa_ident_end_step(&c->ident));
    }
}

static void step(uint32_t late_us)
{
    uint64_t release = fz.now;
    fz.now += fz.c.period_us != 0u ? fz.c.period_us : 1000u;
    fz.now += late_us;
    fa_step(&fz.c, release);
    check_bounds();
    plant_step();
}

static void watchdog(uint64_t advance)
{
    fa_ctrl_t *c = &fz.c;
    int late, driving = fa_sup_driving(&c->sup);
    fz.now += advance;
    late = fz.now - c->last_step_us > c->watchdog_us && fz.now >= c->last_step_us;
    (void)fa_watchdog(c, fz.now);
    if (late && driving && c->period_us != 0u) CHECK(c->sup.state == FA_STATE_FAULT);
    if (late) CHECK(fz.volts == 0.0f || c->period_us == 0u);
}

/* One operation. */
static void run_op(in_t *in, int lockstep)
{
    fa_frame_t f;
    uint8_t op = byte(in) % 12u;
    switch (op) {
    case 0: raw(in, &f); if (feed(&f) && lockstep) step(0u); break;
    case 1: { /* sensors: offset counts, loads, stale or not */
        uint8_t a = byte(in), b = byte(in), d = byte(in);
        sensors(&f, (int32_t)(int8_t)a * ((b & 0x80u) ? 1000 : 1), (int16_t)(int8_t)b * 16, (int16_t)(int8_t)d * 16, (a & 1u) && (d & 1u),
                (b & 0x41u) == 0x41u);
        (void)feed(&f);
        break;
    }
    case 2: { uint8_t r = byte(in), m = byte(in); control(&f, r % 7u, m % 5u, (r & 0x80u) != 0u); (void)feed(&f); break; }
    case 3: step((uint32_t)byte(in) * ((byte(in) & 1u) ? 1000u : 10u)); break;
    case 4: { /* poll a few frames through the port */
        uint8_t k = byte(in) % 9u, max = byte(in) % 12u;
        for (uint8_t i = 0; i < k && fz.qh - fz.qt < 16u; ++i) {
            raw(in, &fz.q[fz.qh % 16u]);
            note_clear(&fz.q[fz.qh % 16u]);
            fz.qh++;
        }
        frames_total += (fz.qh - fz.qt) < max ? (fz.qh - fz.qt) : max;
        if (fa_poll(&fz.c, max) > 0u && lockstep) step(0u);
        break;
    }
    case 5: { /* SYNC ahead by a small, a large or a wrapped amount */
        uint8_t d = byte(in);
        uint32_t to = (d & 0x80u) ? fz.sync + word(in) : fz.sync + (d % 12u);
        sync_frame(&f, to);
        if (feed(&f)) { fz.sync = to; step(0u); }
        break;
    }
    case 6: watchdog((uint64_t)byte(in) * (fz.c.period_us ? fz.c.period_us : 1000u) / 2u); break;
    case 7: { /* run: sensors (sometimes dropped), SYNC in lockstep, a step, n times */
        uint8_t n = byte(in), drop = byte(in);
        for (uint32_t k = 0; k < (uint32_t)n * 8u; ++k) {
            if (drop == 0u || (k % (drop | 1u)) != 0u) { sensors(&f, 0, 0, 0, 0, 0); (void)feed(&f); }
            if (lockstep) {
                sync_frame(&f, ++fz.sync);
                if (feed(&f)) step(0u);
            } else {
                step(0u);
            }
        }
        break;
    }
    case 8: fa_halt(&fz.c); check_bounds(); break;
    case 9: (void)fa_set_mode(&fz.c, (fa_mode_t)(byte(in) % 5u)); break;
    case 10: { /* arm and start with a fresh sample (the quick way into running) */
        uint8_t mode = byte(in) % 5u; /* 0 keeps the mode, 1..4 ff, loop, both, ident */
        sensors(&f, 0, 0, 0, 0, 0); (void)feed(&f);
        control(&f, FA_REQ_SET_MODE, mode, 0); (void)feed(&f);
        control(&f, FA_REQ_ARM, 0, 0); (void)feed(&f);
        control(&f, FA_REQ_START, 0, 0); (void)feed(&f);
        break;
    }
    default: fz.now += (uint64_t)word(in) << (byte(in) % 24u); break; /* time jumps */
    }
}

#include "fuzz_sarm.h"

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void report(void)
{
    fprintf(stderr, "fuzz: frames=%llu\n", frames_total);
    fprintf(stderr, "fuzz: serial_frames=%llu\n", serial_frames);
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    fx_params_t p;
    (void)argc;
    (void)argv;
    fx_default_params(&p);
    fx_build(&fixture1, &p);
    p.q15_uff = 8.0f;
    fx_build(&fixture_q15, &p);
    p.q15_uff = 0.0f;
    p.modes = 2;
    fx_build(&fixture2, &p);
    sz_init_sets();
    atexit(report);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    in_t in = {data, size};
    uint8_t head = byte(&in);
    int lockstep = (head & 4u) != 0u;
    fa_port_t port = {&fz, port_send, port_recv, port_now};
    if (head & 0x10u) return fuzz_sarm(&in, head);
    memset(&fz, 0, sizeof fz);
    peak_volts = 0.0f;
    fz.now = 1000000u;
    switch (head & 3u) {
    case 0: fa_init(&fz.c, &port, fa_tables, FA_TABLE_COUNT, lockstep); break;
    case 1: fa_init(&fz.c, &port, (head & 8u) ? fixture_q15.list : fixture1.list, FA_TABLE_COUNT, lockstep); break;
    case 2: fa_init(&fz.c, &port, fixture2.list, FA_TABLE_COUNT, lockstep); break;
    default: {
        fa_table_region_t region = {&copy, &copy + 1};
        copy_tables();
        corrupt(&in);
        fa_init_in(&fz.c, &port, copy_list, FA_TABLE_COUNT, lockstep, &region);
        break;
    }
    }
    if (fz.c.model == NULL) CHECK(fz.c.sup.state == FA_STATE_FAULT && fz.c.tables.reason != FA_TR_NONE);
    while (in.n > 0u) {
        fa_state_t before = fz.c.sup.state;
        fz.clear_seen = 0;
        run_op(&in, lockstep);
        /* a latched fault leaves only through an accepted clear request, into idle */
        if (before == FA_STATE_FAULT && fz.c.sup.state != FA_STATE_FAULT) {
            CHECK(fz.clear_seen && fz.c.sup.state == FA_STATE_IDLE);
        }
    }
    return 0;
}

#ifdef FA_FUZZ_REPLAY
#include <dirent.h>

/* Replay files or directories of inputs (coverage builds without libFuzzer). */
static void replay_file(const char *path)
{
    static uint8_t buf[1u << 16];
    FILE *fp = fopen(path, "rb");
    size_t n;
    if (fp == NULL) return;
    n = fread(buf, 1u, sizeof buf, fp);
    fclose(fp);
    (void)LLVMFuzzerTestOneInput(buf, n);
    if (getenv("FA_FUZZ_VERBOSE") != NULL) {
        fprintf(stderr, "%s: state %d fault %d tables %s, %lu steps, %lu run steps, peak |V| %.3f\n", path,
                (int)fz.c.sup.state, (int)fz.c.sup.fault, fa_table_reason_name(fz.c.tables.reason),
                (unsigned long)fz.c.step, (unsigned long)fz.c.run_step, (double)peak_volts);
    }
}

int main(int argc, char **argv)
{
    unsigned long files = 0;
    (void)LLVMFuzzerInitialize(&argc, &argv);
    for (int i = 1; i < argc; ++i) {
        DIR *d = opendir(argv[i]);
        if (d == NULL) {
            replay_file(argv[i]);
            files++;
            continue;
        }
        for (struct dirent *e; (e = readdir(d)) != NULL;) {
            char path[4096];
            if (e->d_name[0] == '.') continue;
            snprintf(path, sizeof path, "%s/%s", argv[i], e->d_name);
            replay_file(path);
            files++;
        }
        closedir(d);
    }
    fprintf(stderr, "fuzz replay: %lu inputs\n", files);
    return 0;
}
#endif
