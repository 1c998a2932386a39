/* Tables that the host writes (flexarm tables) and the firmware streams or reads.
 *
 * This header is the contract between the host's code generator (host/flexarm/codegen.py),
 * the model the host computes (flexarm.inversion.firmware_model) and the firmware core.
 * Change it only together with both sides and bump FA_TABLE_SCHEMA.
 *
 * Every table is one `const fa_table_t` in the linker section ".fa_tables" (with its data), so
 * a target can flash the tables apart from the code. At boot the firmware checks every header
 * field, the CRC-32 over header and data (fa_table_crc below), that all tables share one sample
 * period and start time and that the MODEL was discretised at that period, and refuses to arm on
 * any mismatch (tablecheck.h).
 *
 * CRC (schema 2): fa_crc32 over the header fields serialised little-endian in declaration order
 * without padding, crc32 and data left out (magic u32, schema u16, format u16, id, rows, cols
 * u32, period_s, t0_s, scale as their float32 bits, units[16], config_hash[8]: 56 bytes),
 * continued over the rows * cols data values as stored.
 */
#ifndef FLEXARM_FA_TABLES_H
#define FLEXARM_FA_TABLES_H

#include <stdint.h>

#define FA_TABLE_MAGIC  0x42415446u /* "FTAB" little-endian */
#define FA_TABLE_SCHEMA 2u

#if defined(__GNUC__)
#define FA_TABLE_SECTION __attribute__((section(".fa_tables"), used))
#else
#define FA_TABLE_SECTION
#endif

typedef enum {
    FA_FORMAT_F32 = 0, /* data is float[rows * cols] */
    FA_FORMAT_Q15 = 1  /* data is int16_t[rows * cols]; value = scale * raw / 32768 */
} fa_format_t;

typedef enum {
    FA_TABLE_U_FF = 1,       /* 1 col, V: armature-voltage feed-forward u(t) (Sasaki inverse);
                                the command held over [t, t+T] is u_ff(t + T/2)              */
    FA_TABLE_W_B_REF = 2,    /* 1 col, m: base-displacement reference of the same inverse     */
    FA_TABLE_Y_REF = 3,      /* 3 cols, m, m/s, m/s^2: lambda-output reference y, y', y'';
                                the tracked position is y + corr (CORRECTION below)            */
    FA_TABLE_CORRECTION = 4, /* 1 col, m: base set-point correction (Bicchi-Melchiorri), added
                                to the lambda-output position reference in the loop modes     */
    FA_TABLE_MODEL = 5,      /* 1 col, SI: constants of the firmware model, layout below      */
    FA_TABLE_IDENT = 6,      /* 1 col, V: one period of the identification excitation (IDENT
                                mode below), played ident_periods times from run step 0     */
    FA_TABLE_COUNT = 6
} fa_table_id_t;

/* The serial (Denavit-Hartenberg) arm's set, written from a dh_arm config with a [schedule]
 * (flexarm tables; the serial-arm build, sarm.h, streams it). Ids of their own, so neither build
 * can take the other's set. Columns are joints, base to tip, 1..FA_JOINT_MAX; values in rad
 * (revolute joint) or m (prismatic joint). units holds one letter per column, 'r' (rad) or 'm'
 * (m), NUL-padded, the same string in all three tables: 8 joints fit the 16 characters. Rows are
 * the schedule's samples at period_s from t0_s = the first waypoint's time; the run time starts
 * at START, so the first row holds until t0_s and the last one after the end. */
typedef enum {
    FA_TABLE_JOINT_SETPOINT = 16, /* rows x joints: corrected set-points (Bicchi-Melchiorri) */
    FA_TABLE_JOINT_NOMINAL = 17,  /* rows x joints: the schedule's nominal set-points, as long */
    FA_TABLE_JOINT_LIMITS = 18,   /* 1 x joints: tracking bound |encoder - set-point sent|; no
                                     row of the set-point tables steps by more              */
    FA_JOINT_TABLE_FIRST = 16,
    FA_JOINT_TABLE_COUNT = 3
} fa_joint_table_id_t;

#define FA_JOINT_MAX 8u /* joints of the serial arm: JOINT_SETPOINT's sp_joint is 0..7 */

typedef struct {
    uint32_t magic;          /* FA_TABLE_MAGIC */
    uint16_t schema;         /* FA_TABLE_SCHEMA */
    uint16_t format;         /* fa_format_t */
    uint32_t id;             /* fa_table_id_t */
    uint32_t rows;           /* samples in time (FA_MODEL_FLOATS values for MODEL) */
    uint32_t cols;           /* values per sample, row-major (1 for MODEL) */
    float period_s;          /* sample period, the same in every table (the loop period) */
    float t0_s;              /* time of the first sample, the same in every table */
    float scale;             /* Q15 full scale; 1 for F32 */
    char units[16];          /* comma-separated per column, NUL-padded, e.g. "m,m/s,m/s^2" */
    uint32_t crc32;          /* CRC-32 of the header fields and the data (see above) */
    uint8_t config_hash[8];  /* first 8 bytes of the SHA-256 of the producing config */
    const void *data;        /* rows*cols values (in the same section) */
} fa_table_t;

/* Layout of the MODEL table (all float32, SI). The model is the host's N-mode assumed-modes
 * model of the rack arm, generalized coordinates q = [x_b, q_1 .. q_N] (n = N + 1, N <= 4),
 * state x = [q; q'] (2n), discretised at the loop period with zero-order hold.
 *
 *   x[k+1] = A x[k] + B f[k] + E w[k]       f: electromagnetic force on the carriage (N)
 *   z[k]   = C x[k]                           w = [F_tip (N), M_tip (N m)] measured at the wrist
 *   z = [x_b from the encoder (m), root surface strain (-)]
 *   observer (current-estimator form):  x- = A x^ + B f + E w;  x^ = x- + L (z - C x-)
 *   output: y = cy . q (position of the point at lambda), y' = cy . q'
 *   y'' = ay . x + by f + ew . w             (continuous-time, for the inversion law)
 *
 * Law, per mode (the control frame picks it):
 *   FF    volts = u_ff(t), its rounding to the COMMAND's codes carried to the next step
 *   LOOP  v = y''_d + Kd (y'_d - y'^) + Kp (y_d + corr - y^);  f = (v - ay.x^ - ew.w) / by
 *         volts = drive(f)
 *   BOTH  volts = u_ff(t) + (R r1 / K_tau) (Kd (y'_d - y'^) + Kp (y_d + corr - y^)) / by
 *   drive(f) = (R r1 / K_tau) f + (K_b / r1) x_b'^, then clamp to +/- supply, then slew limit.
 *   IDENT volts = e[k] - ident_kp (x_b - x_start) - ident_kd x_b'^     (k: run step)
 *         e[k] = IDENT[k mod rows] for k < K = ident_periods * rows (the excitation, as stored:
 *         held over the step, no interpolation), then 0 for P = round(ident_pause_s / period)
 *         steps (the beam's vibration decays), then the friction ramp of Q = round(
 *         ident_ramp_peak_V / (ident_ramp_rate_V_per_s * period)) steps a quarter, d = peak / Q:
 *         e = d j (j < Q), d (2Q - j) (j < 3Q), d (j - 4Q) (j < 4Q), j = k - K - P (0 V up,
 *         down through 0 to -peak, back to 0), then 0 (done: the hold alone). x_b is the encoder
 *         travel of this step, x_start the one at the start request. The hold is a weak PD
 *         that keeps the carriage near its start; the identification uses the volts sent.
 * Divergence fault when |y_d - y^| > y_err_max (IDENT: |x_b - x_start| > ident_travel_max)
 * or |x^_i| > state_max[i] (any i).
 */
#define FA_MODEL_MAX_N      5   /* n = 1 + N modes, N <= 4 */
#define FA_MODEL_MAX_STATE  (2 * FA_MODEL_MAX_N)
#define FA_MODEL_SENSORS    2   /* encoder x_b, root strain */
#define FA_MODEL_LOADS      2   /* tip force, tip moment */

typedef struct {
    float n;                                           /* n = 1 + N (stored as float)    */
    float period_s;                                    /* discretisation period of A, B, E
                                                          (s): equals every table's period */
    float A[FA_MODEL_MAX_STATE * FA_MODEL_MAX_STATE];  /* row-major 2n x 2n in the top-left */
    float B[FA_MODEL_MAX_STATE];
    float E[FA_MODEL_MAX_STATE * FA_MODEL_LOADS];      /* row-major 2n x 2                */
    float C[FA_MODEL_SENSORS * FA_MODEL_MAX_STATE];    /* row-major 2 x 2n                */
    float L[FA_MODEL_MAX_STATE * FA_MODEL_SENSORS];    /* row-major 2n x 2                */
    float ay[FA_MODEL_MAX_STATE];
    float by;
    float ew[FA_MODEL_LOADS];
    float cy[FA_MODEL_MAX_N];
    float Kp, Kd;                                      /* 1/s^2, 1/s                      */
    float R, K_tau, K_b, r1;                           /* drive: ohm, N m/A, V s/rad, m   */
    float supply_V, slew_V_per_s;
    float y_err_max;                                   /* m                               */
    float state_max[FA_MODEL_MAX_STATE];
    float encoder_m_per_count;                         /* carriage travel per count (m)   */
    float strain_per_unit;                             /* strain = raw * strain_per_unit  */
    float lambda, lambda0;                             /* for the status report           */
    float ident_kp;                                    /* V/m: IDENT hold on x_b - x_start */
    float ident_kd;                                    /* V s/m: ... on x_b'^              */
    float ident_periods;                               /* excitation periods (integer)     */
    float ident_ramp_peak_V;                           /* friction ramp peak (0: no ramp)  */
    float ident_ramp_rate_V_per_s;                     /* ... its slope                    */
    float ident_pause_s;                               /* s of 0 V before the ramp         */
    float ident_travel_max;                            /* m: IDENT divergence bound        */
} fa_model_t;

#define FA_MODEL_FLOATS (sizeof(fa_model_t) / sizeof(float))

#endif
