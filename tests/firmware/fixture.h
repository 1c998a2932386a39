/* Test fixture for the firmware core (header only, so every test image links alone, also on
 * the Cortex-M4 under QEMU): a rack-arm model built in the test, the table set the host would
 * write for it, a plant double and an in-memory port.
 *
 * Model (assumed modes, independent of the host code): carriage travel x_b and N <= 2 mode
 * amplitudes q_k with shapes phi_k(xi) = xi^(k+1), xi = r / l, so that q_1 is the tip deflection
 * of the quadratic shape. With m_b = rho A l,
 *   M = [m_t, b^T; b, M_q],  m_t = M0 + m_b + M_p + J_m1/r1^2 + J_m2/r2^2,
 *   b_k = m_b/(k+2) + M_p,   M_q,jk = m_b/(j+k+3) + M_p + J_p (j+1)(k+1)/l^2,
 *   K_q,jk = EI/l^3 (j+1) j (k+1) k/(j+k-1),   D = diag(c_s + eps1/r1^2 + eps2/r2^2, c_kv K_q),
 * generalized loads of the tip force F and moment Mt: [1; phi_k(1)] F + [0; phi_k'(1)/l] Mt.
 * The lambda-output is y = x_b + sum phi_k(lambda) q_k; for N = 1 its zero dynamics
 * (M_q - b phi(lambda)) q'' + K q = 0 lose stability at lambda0 = sqrt(M_q / b).
 * The discrete model is the zero-order hold of the continuous one (matrix exponential by
 * scaling and squaring), the observer gain the steady-state Kalman gain of the current
 * estimator (Riccati iteration). */
#ifndef FLEXARM_TEST_FIXTURE_H
#define FLEXARM_TEST_FIXTURE_H

#include <math.h>
#include <string.h>

#include "controller.h"
#include "crc32.h"
#include "flexarm.h"

#define FX_MAX_ROWS 3200u
#define FX_NS FA_MODEL_MAX_STATE
#define FX_AUG (FX_NS + 3)

typedef struct {
    int modes;                /* N = 1 or 2 */
    double lambda;            /* output point, fraction of the length */
    double Kp, Kd;            /* 1/s^2, 1/s */
    double T;                 /* loop period, s */
    double t_end;             /* table length, s */
    double stroke, move_start, move_duration; /* smooth move of y_d, m and s */
    double force_amp, moment_amp, load_start, load_rise; /* ramped tip loads */
    double corr;              /* constant base correction in the table, m */
    double supply_V, slew_V_per_s;
    float q15_uff;            /* > 0: store U_FF as Q15 with this full scale */
    /* IDENT: one period of `ident_rows` samples of a sum of three sines (harmonics 1, 3, 7 of
     * the period) with peak amplitude ident_amp, its schedule and hold */
    uint32_t ident_rows;
    double ident_amp, ident_periods, ident_kp, ident_kd, ramp_peak, ramp_rate, travel_max, pause_s;
} fx_params_t;

typedef struct {
    fx_params_t p;
    uint32_t n, ns, rows;
    double Phi[FX_NS * FX_NS], Gam[FX_NS], Ew[FX_NS * 2], C[2 * FX_NS];
    double cy[FA_MODEL_MAX_N], lambda0;
    double R, K_tau, K_b, r1;
    double m_per_count, strain_per_unit;
    fa_model_t model;
    float uff[FX_MAX_ROWS], wb[FX_MAX_ROWS], yref[3 * FX_MAX_ROWS], corr[FX_MAX_ROWS];
    float ident[FX_MAX_ROWS];
    int16_t uff_q15[FX_MAX_ROWS];
    fa_table_t t[FA_TABLE_COUNT];
    const fa_table_t *list[FA_TABLE_COUNT];
} fx_set_t;

/* The default arm (docs/design.md#the-default-arm): aluminium strip 0.5 m x 20 x 2 mm, payload. */
static inline void fx_default_params(fx_params_t *p)
{
    memset(p, 0, sizeof *p);
    p->modes = 1;
    p->lambda = 0.3;
    p->Kp = 400.0;
    p->Kd = 40.0;
    p->T = 1e-3;
    p->t_end = 2.5;
    p->stroke = 0.1;
    p->move_start = 0.5;
    p->move_duration = 1.0;
    p->force_amp = 0.1;
    p->moment_amp = 0.005;
    p->load_start = 0.5;
    p->load_rise = 0.5;
    p->supply_V = 24.0;
    p->slew_V_per_s = 1e4;
    p->ident_rows = 500u;
    p->ident_amp = 1.0;
    p->ident_periods = 3.0;
    p->ident_kp = 3.0;
    p->ident_kd = 0.0;
    p->ramp_peak = 0.2;
    p->ramp_rate = 1.0;
    p->travel_max = 0.1;
    p->pause_s = 0.1;
}

/* The IDENT excitation of the fixture: row k of one period of N rows. */
static inline double fx_excitation(const fx_params_t *p, uint32_t k)
{
    const double pi = 3.14159265358979323846;
    double x = 2.0 * pi * (double)k / (double)p->ident_rows;
    return p->ident_amp * (sin(x) + sin(3.0 * x + 1.0) + sin(7.0 * x + 2.0)) / 3.0;
}

/* y_d, y_d', y_d'' of a cycloidal move (continuous acceleration) of `stroke` in `dur`. */
static inline void fx_move(const fx_params_t *p, double t, double out[3])
{
    const double pi = 3.14159265358979323846;
    double s = (t - p->move_start) / p->move_duration;
    if (s <= 0.0) { out[0] = out[1] = out[2] = 0.0; return; }
    if (s >= 1.0) { out[0] = p->stroke; out[1] = out[2] = 0.0; return; }
    out[0] = p->stroke * (s - sin(2.0 * pi * s) / (2.0 * pi));
    out[1] = p->stroke / p->move_duration * (1.0 - cos(2.0 * pi * s));
    out[2] = p->stroke / (p->move_duration * p->move_duration) * 2.0 * pi * sin(2.0 * pi * s);
}

/* Tip force and moment: linear ramps to their amplitudes. */
static inline void fx_loads(const fx_params_t *p, double t, double w[2])
{
    double s = (t - p->load_start) / p->load_rise;
    s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
    w[0] = p->force_amp * s;
    w[1] = p->moment_amp * s;
}

/* Solve A X = B in place (A n x n, B n x m, row-major, partial pivoting). */
static inline void fx_solve(double *A, double *B, int n, int m)
{
    for (int c = 0; c < n; ++c) {
        int piv = c;
        for (int r = c + 1; r < n; ++r) if (fabs(A[r * n + c]) > fabs(A[piv * n + c])) piv = r;
        for (int k = 0; k < n; ++k) { double t = A[c * n + k]; A[c * n + k] = A[piv * n + k]; A[piv * n + k] = t; }
        for (int k = 0; k < m; ++k) { double t = B[c * m + k]; B[c * m + k] = B[piv * m + k]; B[piv * m + k] = t; }
        for (int r = 0; r < n; ++r) {
            double f;
            if (r == c) continue;
            f = A[r * n + c] / A[c * n + c];
            for (int k = 0; k < n; ++k) A[r * n + k] -= f * A[c * n + k];
            for (int k = 0; k < m; ++k) B[r * m + k] -= f * B[c * m + k];
        }
    }
    for (int r = 0; r < n; ++r) for (int k = 0; k < m; ++k) B[r * m + k] /= A[r * n + r];
}

static inline void fx_matmul(const double *A, const double *B, double *out, int n)
{
    for (int i = 0; i < n; ++i) for (int j = 0; j < n; ++j) {
        double acc = 0.0;
        for (int k = 0; k < n; ++k) acc += A[i * n + k] * B[k * n + j];
        out[i * n + j] = acc;
    }
}

/* exp(X) for an n x n matrix: scale below norm 0.5, Taylor to order 14, square back. */
static inline void fx_expm(const double *X, double *out, int n)
{
    double S[FX_AUG * FX_AUG], term[FX_AUG * FX_AUG], tmp[FX_AUG * FX_AUG], norm = 0.0;
    int squarings = 0;
    for (int i = 0; i < n * n; ++i) norm = fabs(X[i]) > norm ? fabs(X[i]) : norm;
    norm *= n;
    while (norm > 0.5) { norm *= 0.5; ++squarings; }
    for (int i = 0; i < n * n; ++i) S[i] = X[i] / (double)(1 << squarings);
    for (int i = 0; i < n * n; ++i) out[i] = term[i] = (i % (n + 1) == 0) ? 1.0 : 0.0;
    for (int k = 1; k <= 14; ++k) {
        fx_matmul(term, S, tmp, n);
        for (int i = 0; i < n * n; ++i) { term[i] = tmp[i] / k; out[i] += term[i]; }
    }
    for (int s = 0; s < squarings; ++s) {
        fx_matmul(out, out, tmp, n);
        memcpy(out, tmp, sizeof(double) * (size_t)(n * n));
    }
}

/* Mode shape xi^(k+1) and its slope, k = 1..N. */
static inline double fx_phi(int k, double xi) { return pow(xi, k + 1); }
static inline double fx_dphi(int k, double xi) { return (k + 1) * pow(xi, k); }

/* Continuous model of the default arm -> discrete model, observer gain, output rows. */
static inline void fx_build_model(fx_set_t *s)
{
    const double l = 0.5, E = 70e9, rho = 2700.0, wdt = 0.02, h = 0.002, c_kv = 4.8e-4;
    const double Mp = 0.05, Jp = 1e-5, M0 = 0.5, cs = 2.0, r1 = 0.01, r2 = 0.01;
    const double Jm1 = 5e-6, Jm2 = 1e-6, eps1 = 1e-5, eps2 = 1e-5;
    const double EI = E * wdt * h * h * h / 12.0, mb = rho * wdt * h * l;
    int N = s->p.modes, n = N + 1, ns = 2 * n, na = ns + 3;
    double M[FA_MODEL_MAX_N * FA_MODEL_MAX_N] = {0}, K[FA_MODEL_MAX_N * FA_MODEL_MAX_N] = {0};
    double D[FA_MODEL_MAX_N * FA_MODEL_MAX_N] = {0}, G[FA_MODEL_MAX_N * 3] = {0};
    double Mi[FA_MODEL_MAX_N * FA_MODEL_MAX_N], aug[FX_AUG * FX_AUG] = {0}, ex[FX_AUG * FX_AUG];
    s->n = (uint32_t)n;
    s->ns = (uint32_t)ns;
    s->R = 2.0; s->K_tau = 0.05; s->K_b = 0.05; s->r1 = r1;
    s->m_per_count = 2.0 * 3.14159265358979323846 * r1 / 16384.0;
    s->strain_per_unit = 1e-7;
    M[0] = M0 + mb + Mp + Jm1 / (r1 * r1) + Jm2 / (r2 * r2);
    D[0] = cs + eps1 / (r1 * r1) + eps2 / (r2 * r2);
    G[0] = 1.0; G[1] = 1.0; G[2] = 0.0; /* columns: f, F_tip, M_tip */
    for (int j = 1; j <= N; ++j) {
        M[j] = M[j * n] = mb / (j + 2) + Mp;
        G[j * 3 + 1] = fx_phi(j, 1.0);
        G[j * 3 + 2] = fx_dphi(j, 1.0) / l;
        for (int k = 1; k <= N; ++k) {
            M[j * n + k] = mb / (j + k + 3) + Mp + Jp * fx_dphi(j, 1.0) * fx_dphi(k, 1.0) / (l * l);
            K[j * n + k] = EI / (l * l * l) * (j + 1) * j * (k + 1) * k / (double)(j + k - 1);
            D[j * n + k] = c_kv * K[j * n + k];
        }
    }
    /* [Ac Bc Ec] = [0 I 0; -M^-1 K, -M^-1 D, M^-1 G] */
    for (int i = 0; i < n * n; ++i) Mi[i] = 0.0;
    for (int i = 0; i < n; ++i) Mi[i * n + i] = 1.0;
    {
        double Mc[FA_MODEL_MAX_N * FA_MODEL_MAX_N];
        memcpy(Mc, M, sizeof Mc);
        fx_solve(Mc, Mi, n, n);
    }
    for (int i = 0; i < n; ++i) {
        aug[i * na + n + i] = 1.0;
        for (int j = 0; j < n; ++j) {
            double mk = 0.0, md = 0.0;
            for (int k = 0; k < n; ++k) { mk += Mi[i * n + k] * K[k * n + j]; md += Mi[i * n + k] * D[k * n + j]; }
            aug[(n + i) * na + j] = -mk;
            aug[(n + i) * na + n + j] = -md;
        }
        for (int c = 0; c < 3; ++c) {
            double mg = 0.0;
            for (int k = 0; k < n; ++k) mg += Mi[i * n + k] * G[k * 3 + c];
            aug[(n + i) * na + ns + c] = mg;
        }
    }
    /* lambda-output rows from the continuous model: y'' = ay . x + by f + ew . w */
    s->cy[0] = 1.0;
    for (int k = 1; k <= N; ++k) s->cy[k] = fx_phi(k, s->p.lambda);
    memset(&s->model, 0, sizeof s->model);
    for (int j = 0; j < ns; ++j) {
        double a = 0.0;
        for (int i = 0; i < n; ++i) a += s->cy[i] * aug[(n + i) * na + j];
        s->model.ay[j] = (float)a;
    }
    {
        double by = 0.0, e0 = 0.0, e1 = 0.0;
        for (int i = 0; i < n; ++i) {
            by += s->cy[i] * aug[(n + i) * na + ns];
            e0 += s->cy[i] * aug[(n + i) * na + ns + 1];
            e1 += s->cy[i] * aug[(n + i) * na + ns + 2];
        }
        s->model.by = (float)by; s->model.ew[0] = (float)e0; s->model.ew[1] = (float)e1;
    }
    for (int i = 0; i < na * na; ++i) aug[i] *= s->p.T;
    fx_expm(aug, ex, na);
    memset(s->Phi, 0, sizeof s->Phi);
    memset(s->Gam, 0, sizeof s->Gam);
    memset(s->Ew, 0, sizeof s->Ew);
    memset(s->C, 0, sizeof s->C);
    for (int i = 0; i < ns; ++i) {
        for (int j = 0; j < ns; ++j) s->Phi[i * FX_NS + j] = ex[i * na + j];
        s->Gam[i] = ex[i * na + ns];
        s->Ew[i * 2] = ex[i * na + ns + 1];
        s->Ew[i * 2 + 1] = ex[i * na + ns + 2];
    }
    s->C[0] = 1.0;                              /* encoder: x_b */
    for (int k = 1; k <= N; ++k) {              /* root strain (h/2) w''(0) / l^2 */
        double d2 = (k == 1) ? 2.0 : 0.0;        /* phi_k''(0) */
        s->C[FX_NS + k] = 0.5 * h * d2 / (l * l);
    }
    s->lambda0 = (N == 1) ? sqrt(M[n + 1] / M[1]) : 0.0;
    /* Kalman gain of the current estimator: force noise on the carriage and on the modes. */
    {
        double P[FX_NS * FX_NS] = {0}, Pm[FX_NS * FX_NS], tmp[FX_NS * FX_NS];
        double Rz[2] = {pow(s->m_per_count, 2) / 12.0 + 1e-12, pow(s->strain_per_unit, 2) / 12.0 + 1e-14};
        double L[FX_NS * 2] = {0};
        for (int i = 0; i < ns; ++i) P[i * ns + i] = 1e-6;
        for (int it = 0; it < 3000; ++it) {
            double S[4], PCt[FX_NS * 2], change = 0.0, size = 0.0;
            /* Pm = Phi P Phi^T + Q, Q = Gam Gam^T sigma_f^2 + small diagonal on the modes */
            for (int i = 0; i < ns; ++i) for (int j = 0; j < ns; ++j) {
                double acc = 0.0;
                for (int k = 0; k < ns; ++k) acc += s->Phi[i * FX_NS + k] * P[k * ns + j];
                tmp[i * ns + j] = acc;
            }
            for (int i = 0; i < ns; ++i) for (int j = 0; j < ns; ++j) {
                double acc = 0.0;
                for (int k = 0; k < ns; ++k) acc += tmp[i * ns + k] * s->Phi[j * FX_NS + k];
                Pm[i * ns + j] = acc + s->Gam[i] * s->Gam[j] * 0.25
                               + (i == j ? 1e-14 : 0.0);
            }
            for (int i = 0; i < ns; ++i) for (int r = 0; r < 2; ++r) {
                double acc = 0.0;
                for (int k = 0; k < ns; ++k) acc += Pm[i * ns + k] * s->C[r * FX_NS + k];
                PCt[i * 2 + r] = acc;
            }
            for (int r = 0; r < 2; ++r) for (int q = 0; q < 2; ++q) {
                double acc = 0.0;
                for (int k = 0; k < ns; ++k) acc += s->C[r * FX_NS + k] * PCt[k * 2 + q];
                S[r * 2 + q] = acc + (r == q ? Rz[r] : 0.0);
            }
            {
                double det = S[0] * S[3] - S[1] * S[2];
                double Si[4] = {S[3] / det, -S[1] / det, -S[2] / det, S[0] / det};
                for (int i = 0; i < ns; ++i) for (int q = 0; q < 2; ++q) {
                    double g = PCt[i * 2] * Si[q] + PCt[i * 2 + 1] * Si[2 + q];
                    change += fabs(g - L[i * 2 + q]);
                    size += fabs(g);
                    L[i * 2 + q] = g;
                }
            }
            if (it > 10 && change <= 1e-10 * size) break; /* converged */
            /* P = (I - L C) Pm */
            for (int i = 0; i < ns; ++i) for (int j = 0; j < ns; ++j) {
                double acc = Pm[i * ns + j];
                for (int k = 0; k < ns; ++k) {
                    double lc = L[i * 2] * s->C[k] + L[i * 2 + 1] * s->C[FX_NS + k];
                    acc -= lc * Pm[k * ns + j];
                }
                P[i * ns + j] = acc;
            }
        }
        for (int i = 0; i < ns * 2; ++i) s->model.L[i] = (float)L[i];
    }
    s->model.n = (float)n;
    s->model.period_s = (float)s->p.T;
    for (int i = 0; i < ns; ++i) {
        for (int j = 0; j < ns; ++j) s->model.A[i * FX_NS + j] = (float)s->Phi[i * FX_NS + j];
        s->model.B[i] = (float)s->Gam[i];
        s->model.E[i * 2] = (float)s->Ew[i * 2];
        s->model.E[i * 2 + 1] = (float)s->Ew[i * 2 + 1];
        s->model.C[i] = (float)s->C[i];
        s->model.C[FX_NS + i] = (float)s->C[FX_NS + i];
        s->model.state_max[i] = i < n ? (i == 0 ? 1.0f : 0.05f) : (i == n ? 5.0f : 20.0f);
    }
    for (int i = 0; i < n; ++i) s->model.cy[i] = (float)s->cy[i];
    s->model.Kp = (float)s->p.Kp;
    s->model.Kd = (float)s->p.Kd;
    s->model.R = (float)s->R; s->model.K_tau = (float)s->K_tau;
    s->model.K_b = (float)s->K_b; s->model.r1 = (float)s->r1;
    s->model.supply_V = (float)s->p.supply_V;
    s->model.slew_V_per_s = (float)s->p.slew_V_per_s;
    s->model.y_err_max = 0.01f;
    s->model.encoder_m_per_count = (float)s->m_per_count;
    s->model.strain_per_unit = (float)s->strain_per_unit;
    s->model.lambda = (float)s->p.lambda;
    s->model.lambda0 = (float)s->lambda0;
    s->model.ident_kp = (float)s->p.ident_kp;
    s->model.ident_kd = (float)s->p.ident_kd;
    s->model.ident_periods = (float)s->p.ident_periods;
    s->model.ident_ramp_peak_V = (float)s->p.ramp_peak;
    s->model.ident_ramp_rate_V_per_s = (float)s->p.ramp_rate;
    s->model.ident_travel_max = (float)s->p.travel_max;
    s->model.ident_pause_s = (float)s->p.pause_s;
}

/* Carriage force of armature voltage V at carriage speed v (the motor model of drive.h). */
static inline double fx_force(const fx_set_t *s, double volts, double v)
{
    return s->K_tau / (s->R * s->r1) * (volts - s->K_b / s->r1 * v);
}

/* The feed-forward of the model: full-order inversion (De Luca et al. eq. 2-3) integrated on
 * the discrete model from rest, u* from the exact state at each sample. For lambda > lambda0
 * this causal generator is unbounded (unstable zero dynamics): the table is left at zero. */
static inline void fx_generate_feedforward(fx_set_t *s)
{
    double x[FX_NS] = {0}, xn[FX_NS];
    uint32_t ns = s->ns;
    if (s->lambda0 > 0.0 && s->p.lambda > s->lambda0) return;
    for (uint32_t k = 0; k < s->rows; ++k) {
        double t = k * s->p.T, yr[3], w[2], drift, f, volts;
        fx_move(&s->p, t, yr);
        fx_loads(&s->p, t, w);
        drift = s->model.ew[0] * w[0] + s->model.ew[1] * w[1];
        for (uint32_t i = 0; i < ns; ++i) drift += s->model.ay[i] * x[i];
        f = (yr[2] - drift) / s->model.by;
        volts = s->R * s->r1 / s->K_tau * f + s->K_b / s->r1 * x[s->n];
        s->uff[k] = (float)volts;
        s->wb[k] = (float)x[0];
        for (uint32_t i = 0; i < ns; ++i) {
            double acc = s->Gam[i] * f + s->Ew[i * 2] * w[0] + s->Ew[i * 2 + 1] * w[1];
            for (uint32_t j = 0; j < ns; ++j) acc += s->Phi[i * FX_NS + j] * x[j];
            xn[i] = acc;
        }
        memcpy(x, xn, sizeof x);
    }
}

static inline void fx_header(fa_table_t *t, uint32_t id, uint32_t rows, uint32_t cols,
                             float period, const void *data, const char *units)
{
    static const uint8_t hash[8] = {0xf1, 0xe2, 0xa3, 0x04, 0x05, 0x06, 0x07, 0x08};
    memset(t, 0, sizeof *t);
    t->magic = FA_TABLE_MAGIC;
    t->schema = FA_TABLE_SCHEMA;
    t->format = FA_FORMAT_F32;
    t->id = id;
    t->rows = rows;
    t->cols = cols;
    t->period_s = period;
    t->t0_s = 0.0f;
    t->scale = 1.0f;
    strncpy(t->units, units, sizeof t->units - 1u);
    memcpy(t->config_hash, hash, sizeof hash);
    t->data = data;
}

/* CRC-32 of a table as fa_tables.h defines it, serialised here on its own (not with the
 * core's fa_table_crc): header fields little-endian without padding, then the data. */
static inline uint32_t fx_table_crc(const fa_table_t *t)
{
    uint8_t h[56];
    uint32_t w[8];
    size_t bytes = (size_t)t->rows * t->cols * (t->format == FA_FORMAT_Q15 ? 2u : 4u);
    w[0] = t->magic;
    w[1] = (uint32_t)t->schema | ((uint32_t)t->format << 16);
    w[2] = t->id;
    w[3] = t->rows;
    w[4] = t->cols;
    memcpy(&w[5], &t->period_s, 4);
    memcpy(&w[6], &t->t0_s, 4);
    memcpy(&w[7], &t->scale, 4);
    for (int i = 0; i < 8; ++i) {
        for (int b = 0; b < 4; ++b) h[4 * i + b] = (uint8_t)(w[i] >> (8 * b));
    }
    memcpy(h + 32, t->units, 16);
    memcpy(h + 48, t->config_hash, 8);
    return fa_crc32(fa_crc32(0u, h, sizeof h), t->data, bytes);
}

/* Recompute the CRC of table i after a test changed its data or header. */
static inline void fx_recrc(fx_set_t *s, int i)
{
    s->t[i].crc32 = fx_table_crc(&s->t[i]);
}

/* Build the model, the references, the feed-forward, the excitation and the six tables with
 * their CRCs. */
static inline void fx_build(fx_set_t *s, const fx_params_t *p)
{
    memset(s, 0, sizeof *s);
    s->p = *p;
    s->rows = (uint32_t)(p->t_end / p->T + 0.5) + 1u;
    if (s->rows > FX_MAX_ROWS) s->rows = FX_MAX_ROWS;
    fx_build_model(s);
    for (uint32_t k = 0; k < s->rows; ++k) {
        double yr[3];
        fx_move(p, k * p->T, yr);
        for (int c = 0; c < 3; ++c) s->yref[3 * k + c] = (float)yr[c];
        s->corr[k] = (float)p->corr;
    }
    fx_generate_feedforward(s);
    /* uff[k] is u* at t_k; the firmware reads U_FF at mid-step, between two samples (every
     * table shares the grid t_k = k T, fa_tables.h) */
    fx_header(&s->t[0], FA_TABLE_U_FF, s->rows, 1, (float)p->T, s->uff, "V");
    if (p->q15_uff > 0.0f) {
        for (uint32_t k = 0; k < s->rows; ++k) {
            double r = s->uff[k] / p->q15_uff * 32768.0;
            s->uff_q15[k] = (int16_t)(r > 32767.0 ? 32767.0 : (r < -32768.0 ? -32768.0 : floor(r + 0.5)));
        }
        s->t[0].format = FA_FORMAT_Q15;
        s->t[0].scale = p->q15_uff;
        s->t[0].data = s->uff_q15;
    }
    fx_header(&s->t[1], FA_TABLE_W_B_REF, s->rows, 1, (float)p->T, s->wb, "m");
    fx_header(&s->t[2], FA_TABLE_Y_REF, s->rows, 3, (float)p->T, s->yref, "m,m/s,m/s^2");
    fx_header(&s->t[3], FA_TABLE_CORRECTION, s->rows, 1, (float)p->T, s->corr, "m");
    fx_header(&s->t[4], FA_TABLE_MODEL, (uint32_t)FA_MODEL_FLOATS, 1, (float)p->T, &s->model, "SI");
    for (uint32_t k = 0; k < p->ident_rows && k < FX_MAX_ROWS; ++k) s->ident[k] = (float)fx_excitation(p, k);
    fx_header(&s->t[5], FA_TABLE_IDENT, p->ident_rows < FX_MAX_ROWS ? p->ident_rows : FX_MAX_ROWS, 1,
              (float)p->T, s->ident, "V");
    for (int i = 0; i < FA_TABLE_COUNT; ++i) {
        fx_recrc(s, i);
        s->list[i] = &s->t[i];
    }
}

/* After copying a set with memcpy: point its tables and list at its own arrays. */
static inline void fx_relink(fx_set_t *s)
{
    s->t[0].data = s->t[0].format == FA_FORMAT_Q15 ? (const void *)s->uff_q15 : (const void *)s->uff;
    s->t[1].data = s->wb;
    s->t[2].data = s->yref;
    s->t[3].data = s->corr;
    s->t[4].data = &s->model;
    s->t[5].data = s->ident;
    for (int i = 0; i < FA_TABLE_COUNT; ++i) s->list[i] = &s->t[i];
}

/* ---- plant double: the same discrete model, driven by the COMMAND frames ---- */

typedef struct {
    const fx_set_t *s;
    double x[FX_NS];
    double t;
    uint8_t seq;
} fx_plant_t;

static inline void fx_plant_init(fx_plant_t *pl, const fx_set_t *s)
{
    memset(pl, 0, sizeof *pl);
    pl->s = s;
}

/* True lambda-output of the plant. */
static inline double fx_plant_y(const fx_plant_t *pl)
{
    double y = 0.0;
    for (uint32_t i = 0; i < pl->s->n; ++i) y += pl->s->cy[i] * pl->x[i];
    return y;
}

static inline long fx_round(double v)
{
    return (long)floor(v + 0.5);
}

/* The SENSORS frame of the current state (quantized as the sensors would). */
static inline void fx_plant_sensors(fx_plant_t *pl, fa_frame_t *f)
{
    const fx_set_t *s = pl->s;
    struct flexarm_sensors_t m;
    double w[2], strain = 0.0;
    fx_loads(&s->p, pl->t, w);
    for (uint32_t i = 0; i < s->ns; ++i) strain += s->C[FX_NS + i] * pl->x[i];
    m.encoder_counts = (int32_t)fx_round(pl->x[0] / s->m_per_count);
    m.root_strain_raw = (int16_t)fx_round(strain / s->strain_per_unit);
    m.tip_force = (int16_t)fx_round(w[0] / 0.001);
    m.tip_moment = (int16_t)fx_round(w[1] / 0.0001);
    m.sensor_seq = ++pl->seq;
    memset(f, 0, sizeof *f);
    f->id = FLEXARM_SENSORS_FRAME_ID;
    f->dlc = FLEXARM_SENSORS_LENGTH;
    (void)flexarm_sensors_pack(f->data, &m, sizeof f->data);
}

/* Advance one period under armature voltage volts. */
static inline void fx_plant_step(fx_plant_t *pl, double volts)
{
    const fx_set_t *s = pl->s;
    double xn[FX_NS], w[2];
    double f = fx_force(s, volts, pl->x[s->n]);
    fx_loads(&s->p, pl->t, w);
    for (uint32_t i = 0; i < s->ns; ++i) {
        double acc = s->Gam[i] * f + s->Ew[i * 2] * w[0] + s->Ew[i * 2 + 1] * w[1];
        for (uint32_t j = 0; j < s->ns; ++j) acc += s->Phi[i * FX_NS + j] * pl->x[j];
        xn[i] = acc;
    }
    memcpy(pl->x, xn, sizeof(double) * s->ns);
    pl->t += s->p.T;
}

/* ---- in-memory port: a receive queue into the core, the frames it sent, a fake clock ---- */

#define FX_QUEUE 64u

typedef struct {
    fa_frame_t rx[FX_QUEUE];
    uint32_t rx_head, rx_tail;
    fa_frame_t last_command, last_status, last_heartbeat;
    uint32_t sent, commands, statuses, heartbeats;
    uint32_t refuse;           /* the next `refuse` sends fail (a full transmit queue) */
    uint32_t refused;
    uint64_t now_us;
    uint64_t step_cost_us; /* the clock advances by this much per now_us() call */
    uint8_t control_seq;
} fx_port_t;

static inline int fx_port_send(void *user, const fa_frame_t *f)
{
    fx_port_t *p = (fx_port_t *)user;
    if (p->refuse > 0u) {
        p->refuse--;
        p->refused++;
        return -1;
    }
    p->sent++;
    if (f->id == FLEXARM_COMMAND_FRAME_ID) { p->last_command = *f; p->commands++; }
    if (f->id == FLEXARM_STATUS_FRAME_ID) { p->last_status = *f; p->statuses++; }
    if (f->id == FLEXARM_HEARTBEAT_FRAME_ID) { p->last_heartbeat = *f; p->heartbeats++; }
    return 0;
}

static inline int fx_port_recv(void *user, fa_frame_t *f)
{
    fx_port_t *p = (fx_port_t *)user;
    if (p->rx_head == p->rx_tail) return 0;
    *f = p->rx[p->rx_tail++ % FX_QUEUE];
    return 1;
}

static inline uint64_t fx_port_now(void *user)
{
    fx_port_t *p = (fx_port_t *)user;
    p->now_us += p->step_cost_us;
    return p->now_us;
}

static inline fa_port_t fx_port_make(fx_port_t *p)
{
    fa_port_t port;
    memset(p, 0, sizeof *p);
    port.user = p;
    port.send = fx_port_send;
    port.recv = fx_port_recv;
    port.now_us = fx_port_now;
    return port;
}

static inline void fx_port_push(fx_port_t *p, const fa_frame_t *f)
{
    p->rx[p->rx_head++ % FX_QUEUE] = *f;
}

static inline void fx_control_frame(fa_frame_t *f, uint8_t request, uint8_t mode, uint8_t seq)
{
    struct flexarm_control_t m;
    m.request = request;
    m.control_mode = mode;
    m.control_seq = seq;
    memset(f, 0, sizeof *f);
    f->id = FLEXARM_CONTROL_FRAME_ID;
    f->dlc = FLEXARM_CONTROL_LENGTH;
    (void)flexarm_control_pack(f->data, &m, sizeof f->data);
}

/* Send a control request straight into the core (next control sequence number). */
static inline void fx_request(fa_ctrl_t *c, fx_port_t *p, uint8_t request, uint8_t mode)
{
    fa_frame_t f;
    fx_control_frame(&f, request, mode, ++p->control_seq);
    (void)fa_on_frame(c, &f);
}

/* Armature voltage of the last COMMAND frame, decoded independently of the codec. */
static inline double fx_command_volts(const fx_port_t *p)
{
    int16_t raw = (int16_t)(p->last_command.data[0] | (p->last_command.data[1] << 8));
    return raw * 0.001;
}

/* One closed-loop step: the plant's sensors in, a control step, the command to the plant. */
static inline void fx_loop_step(fa_ctrl_t *c, fx_port_t *p, fx_plant_t *pl)
{
    fa_frame_t f;
    fx_plant_sensors(pl, &f);
    (void)fa_on_frame(c, &f);
    fa_step(c, p->now_us);
    fx_plant_step(pl, fx_command_volts(p));
}

#endif
