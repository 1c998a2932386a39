/* sil_plant: the SIL plant stepped in C (see plant_step.h); host/flexarm/rig.py's RigStepper is
 * the reference, and the derivation of the sub-step scheme (friction, current limit, backlash)
 * is in its docstring. */
#include "plant_step.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PLAN_MAGIC "FAPL"
#define PLAN_VERSION 1u

enum { /* i32 header words after magic and version: rig.PLAN_INTS */
    I_N, I_NOUT, I_NSYS, I_SUBSTEPS, I_LINEAR, I_FRICTION, I_CURRENT_LIMIT, I_BACKLASH,
    I_CURRENT_INDEX, I_LATENCY, I_BUFFERED, I_STUCK, I_LAST_SYS, I_K, I_NLOADS, I_NNOISE, I_COUNT
};
enum { /* f64 header values: rig.PLAN_DOUBLES */
    D_SUPPLY, D_RESISTANCE, D_EMF, D_CURRENT_LIMIT, D_CURRENT_SCALE, D_COULOMB, D_STATIC,
    D_STIFFNESS, D_DRIVE_DAMPING, D_HALF_BACKLASH, D_COUNT_LENGTH, D_STRAIN_NOISE, D_FORCE_NOISE,
    D_MOMENT_NOISE, D_ENCODER_GAIN, D_STRAIN_GAIN, D_STRAIN_OFFSET, D_FORCE_OFFSET,
    D_MOMENT_OFFSET, D_COUNT
};

typedef struct {
    const unsigned char *p, *end;
} cursor_t;

static int take(cursor_t *c, void *dst, size_t n)
{
    if ((size_t)(c->end - c->p) < n) return -1;
    memcpy(dst, c->p, n);
    c->p += n;
    return 0;
}

/* dot product of two rows of n, four partial sums (the compiler keeps them in registers) */
static double dot(const double *a, const double *x, uint32_t n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    uint32_t j = 0;
    for (; j + 4u <= n; j += 4u) {
        s0 += a[j] * x[j];
        s1 += a[j + 1u] * x[j + 1u];
        s2 += a[j + 2u] * x[j + 2u];
        s3 += a[j + 3u] * x[j + 3u];
    }
    for (; j < n; ++j) s0 += a[j] * x[j];
    return (s0 + s1) + (s2 + s3);
}

static double dot_w(const double *b, const double *w)
{
    return b[0] * w[0] + b[1] * w[1] + b[2] * w[2] + b[3] * w[3] + b[4] * w[4];
}

void sil_plant_free(sil_plant_t *p)
{
    free(p->mem);
    memset(p, 0, sizeof *p);
}

size_t sil_plant_load(sil_plant_t *p, const void *buf, size_t len, const char **why)
{
    cursor_t c;
    char magic[4];
    uint32_t version, n;
    int32_t h[I_COUNT];
    double d[D_COUNT];
    size_t count, nsys = 1u;
    double *m;
    memset(p, 0, sizeof *p);
    c.p = buf;
    c.end = c.p + len;
    *why = "plant plan too short";
    if (take(&c, magic, 4) || take(&c, &version, 4)) return 0;
    if (memcmp(magic, PLAN_MAGIC, 4) != 0 || version != PLAN_VERSION) {
        *why = "not a plant plan of this version";
        return 0;
    }
    if (take(&c, h, sizeof h) || take(&c, d, sizeof d)) return 0;
    *why = "plant plan out of range";
    if (h[I_N] <= 0 || h[I_N] > 4096 || h[I_NOUT] != SIL_NOUT || h[I_SUBSTEPS] <= 0 || h[I_NLOADS] <= 0 ||
        h[I_NNOISE] < 0 || h[I_LATENCY] < 0 || (uint32_t)h[I_LATENCY] > SIL_LATENCY_MAX || h[I_BUFFERED] < 0 ||
        h[I_BUFFERED] > h[I_LATENCY] + 1 || h[I_CURRENT_INDEX] < -1 || h[I_CURRENT_INDEX] >= h[I_N] || h[I_K] < 0)
        return 0;
    n = (uint32_t)h[I_N];
    p->n = n;
    p->substeps = (uint32_t)h[I_SUBSTEPS];
    p->nloads = (uint32_t)h[I_NLOADS];
    p->nnoise = (uint32_t)h[I_NNOISE];
    p->latency = (uint32_t)h[I_LATENCY];
    p->linear = h[I_LINEAR] != 0;
    p->friction = h[I_FRICTION] != 0;
    p->current_limit = h[I_CURRENT_LIMIT] != 0;
    p->backlash = h[I_BACKLASH] != 0;
    p->current_index = h[I_CURRENT_INDEX];
    p->stuck = h[I_STUCK] != 0;
    p->k = (uint32_t)h[I_K];
    p->present[0] = 1;
    p->present[1] = p->current_limit;
    p->present[2] = p->backlash;
    p->present[3] = p->current_limit && p->backlash;
    nsys = (size_t)(p->present[0] + p->present[1] + p->present[2] + p->present[3]);
    if ((size_t)h[I_NSYS] != nsys || h[I_LAST_SYS] < 0 || (size_t)h[I_LAST_SYS] >= nsys) return 0;
    p->supply = d[D_SUPPLY];
    p->resistance = d[D_RESISTANCE];
    p->emf = d[D_EMF];
    p->i_max = d[D_CURRENT_LIMIT];
    p->i_scale = d[D_CURRENT_SCALE];
    p->coulomb = d[D_COULOMB];
    p->stat = d[D_STATIC];
    p->stiffness = d[D_STIFFNESS];
    p->drive_damping = d[D_DRIVE_DAMPING];
    p->half_backlash = d[D_HALF_BACKLASH];
    p->count_length = d[D_COUNT_LENGTH];
    p->noise_sd[0] = d[D_STRAIN_NOISE];
    p->noise_sd[1] = d[D_FORCE_NOISE];
    p->noise_sd[2] = d[D_MOMENT_NOISE];
    p->encoder_gain = d[D_ENCODER_GAIN];
    p->strain_gain = d[D_STRAIN_GAIN];
    p->strain_offset = d[D_STRAIN_OFFSET];
    p->force_offset = d[D_FORCE_OFFSET];
    p->moment_offset = d[D_MOMENT_OFFSET];
    /* every array in one block: x, xn, C, four rows, the systems, loads, noise */
    count = 2u * n + (size_t)SIL_NOUT * n + 4u * n +
            nsys * ((size_t)n * n + (size_t)n * SIL_NW + (size_t)SIL_NOUT * SIL_NW + 1u) + 2u * p->nloads +
            3u * (size_t)p->nnoise;
    p->mem = m = malloc(count * sizeof *m + 1u);
    *why = "out of memory";
    if (m == NULL) return 0;
    *why = "plant plan too short";
#define TAKE(dst, cnt)                                            \
    do {                                                          \
        if (take(&c, (dst), (size_t)(cnt) * sizeof(double))) {    \
            sil_plant_free(p);                                    \
            return 0;                                             \
        }                                                         \
    } while (0)
    p->x = m;
    m += n;
    p->xn = m;
    m += n;
    TAKE(p->x, n);
    TAKE(p->y, SIL_NOUT);
    TAKE(p->w, SIL_NW);
    p->C = m;
    TAKE(m, (size_t)SIL_NOUT * n);
    m += (size_t)SIL_NOUT * n;
    p->row_vc = m;
    TAKE(m, n);
    m += n;
    p->row_vm = m;
    TAKE(m, n);
    m += n;
    p->row_d = m;
    TAKE(m, n);
    m += n;
    p->row_dv = m;
    TAKE(m, n);
    m += n;
    {
        size_t listed = 0;
        for (int s = 0; s < SIL_SYSTEMS; ++s) {
            if (!p->present[s]) continue;
            if (listed == (size_t)h[I_LAST_SYS]) p->last = s;
            ++listed;
            p->sys[s].Ad = m;
            TAKE(m, (size_t)n * n);
            m += (size_t)n * n;
            p->sys[s].Bd = m;
            TAKE(m, (size_t)n * SIL_NW);
            m += (size_t)n * SIL_NW;
            p->sys[s].Ds = m;
            TAKE(m, (size_t)SIL_NOUT * SIL_NW);
            m += (size_t)SIL_NOUT * SIL_NW;
            TAKE(&p->sys[s].g, 1);
        }
    }
    p->F = m;
    TAKE(m, p->nloads);
    m += p->nloads;
    p->M = m;
    TAKE(m, p->nloads);
    m += p->nloads;
    p->noise = m;
    TAKE(m, 3u * (size_t)p->nnoise);
#undef TAKE
    for (int32_t i = 0; i < h[I_BUFFERED]; ++i) {
        sil_reading_t *r = &p->ring[i];
        if (take(&c, &r->encoder_counts, 4) || take(&c, &r->root_strain, 8) || take(&c, &r->tip_force, 8) ||
            take(&c, &r->tip_moment, 8)) {
            sil_plant_free(p);
            return 0;
        }
    }
    p->ring_count = (uint32_t)h[I_BUFFERED];
    p->ring_head = 0;
    *why = NULL;
    return (size_t)(c.p - (const unsigned char *)buf);
}

/* xn = Ad x + Bd w of system s */
static void advance(sil_plant_t *p, const sil_system_t *s, const double *w)
{
    const uint32_t n = p->n;
    for (uint32_t i = 0; i < n; ++i) p->xn[i] = dot(s->Ad + (size_t)i * n, p->x, n) + dot_w(s->Bd + (size_t)i * SIL_NW, w);
}

/* The current limit at the start of a sub-step (rig.RigStepper._current): 1 for the
 * current-driven system, *drive set to its input (volts, or the held current in amps). */
static int current_mode(sil_plant_t *p, double u, double *drive)
{
    const double vm = dot(p->row_vm, p->x, p->n);
    double i;
    *drive = u;
    if (p->current_index < 0) {
        i = (u - p->emf * vm) / p->resistance;
        if (fabs(i) > p->i_max) {
            *drive = copysign(p->i_max, i);
            return 1;
        }
        return 0;
    }
    i = p->x[p->current_index] * p->i_scale;
    if (fabs(i) > p->i_max) {
        i = copysign(p->i_max, i);
        p->x[p->current_index] = i / p->i_scale;
    }
    return fabs(i) >= p->i_max && copysign(1.0, i) * (u - p->resistance * i - p->emf * vm) > 0.0;
}

/* Backlash at the start of a sub-step (rig.RigStepper._contact): 1 in the dead band, else 0
 * with *pair the spring's offset force pair. */
static int in_gap(const sil_plant_t *p, double *pair)
{
    const double d = dot(p->row_d, p->x, p->n), half = p->half_backlash;
    double side, force;
    *pair = 0.0;
    if (fabs(d) <= half) return 1;
    side = copysign(1.0, d);
    force = p->stiffness * (d - side * half) + p->drive_damping * dot(p->row_dv, p->x, p->n);
    if (force * side <= 0.0) return 1;
    *pair = -side * p->stiffness * half;
    return 0;
}

void sil_plant_step(sil_plant_t *p, double volts)
{
    const uint32_t n = p->n, kl = p->k < p->nloads - 1u ? p->k : p->nloads - 1u;
    const double u = fmin(fmax(volts, -p->supply), p->supply);
    const sil_system_t *s = &p->sys[0];
    double w[SIL_NW];
    int sys = 0;
    w[SIL_W_DRIVE] = u;
    w[SIL_W_TIP_FORCE] = p->F[kl];
    w[SIL_W_TIP_MOMENT] = p->M[kl];
    w[SIL_W_CARRIAGE] = 0.0;
    w[SIL_W_PAIR] = 0.0;
    for (uint32_t sub = 0; sub < (p->linear ? 1u : p->substeps); ++sub) {
        double *t;
        int cur = 0, gap = 0;
        w[SIL_W_DRIVE] = u;
        w[SIL_W_CARRIAGE] = 0.0;
        w[SIL_W_PAIR] = 0.0;
        if (p->current_limit) cur = current_mode(p, u, &w[SIL_W_DRIVE]);
        if (p->backlash) gap = in_gap(p, &w[SIL_W_PAIR]);
        sys = cur + 2 * gap;
        s = &p->sys[sys];
        advance(p, s, w);
        if (p->friction) {
            const double v_free = dot(p->row_vc, p->xn, n), f_stop = -v_free / s->g;
            double f;
            if (fabs(f_stop) <= (p->stuck ? p->stat : p->coulomb)) {
                f = f_stop;
                p->stuck = 1;
            } else {
                f = -copysign(p->coulomb, v_free);
                p->stuck = 0;
            }
            w[SIL_W_CARRIAGE] = f;
            for (uint32_t i = 0; i < n; ++i) p->xn[i] = p->xn[i] + s->Bd[(size_t)i * SIL_NW + SIL_W_CARRIAGE] * f;
        }
        t = p->x; /* the new state is x; the old one the next scratch */
        p->x = p->xn;
        p->xn = t;
    }
    for (int r = 0; r < SIL_NOUT; ++r) p->y[r] = dot(p->C + (size_t)r * n, p->x, n) + dot_w(s->Ds + (size_t)r * SIL_NW, w);
    memcpy(p->w, w, sizeof w);
    p->last = sys;
    p->k++;
}

int sil_plant_read(sil_plant_t *p, sil_reading_t *rd)
{
    const double *g;
    const uint32_t cap = p->latency + 1u;
    sil_reading_t now;
    if (p->draws >= p->nnoise) return -1;
    g = p->noise + 3u * (size_t)p->draws++;
    {   /* the cast only in range (NaN fails the compare): else a count beyond the DBC's range,
         * which the node sends as the invalid code */
        const double counts = rint(p->y[SIL_MOTOR] * p->encoder_gain / p->count_length);
        now.encoder_counts = (counts >= -2147483647.0 && counts <= 2147483647.0) ? (int32_t)counts : INT32_MIN;
    }
    now.root_strain = p->strain_gain * p->y[SIL_STRAIN] + p->strain_offset + p->noise_sd[0] * g[0];
    now.tip_force = p->y[SIL_WRIST_FORCE] + p->force_offset + p->noise_sd[1] * g[1];
    now.tip_moment = p->y[SIL_WRIST_MOMENT] + p->moment_offset + p->noise_sd[2] * g[2];
    if (p->ring_count < cap) {
        p->ring[(p->ring_head + p->ring_count) % cap] = now;
        p->ring_count++;
    } else {
        p->ring[p->ring_head] = now;
        p->ring_head = (p->ring_head + 1u) % cap;
    }
    *rd = p->ring[p->ring_head];
    return 0;
}
