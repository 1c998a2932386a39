/* sil_plant: the SIL plant's finite-element arm with the rig's effects, stepped in C from a
 * plan (host tooling beside the firmware, not firmware: it allocates and may be slow to load).
 *
 * The plan is written by host/flexarm/rig.py (RigStepper.plan), which is also the reference
 * this code follows operation by operation: exact zero-order-hold matrices of every linear
 * system the plant switches between (rigid or compliant drive; voltage- or current-driven;
 * teeth in contact or apart in the dead band), the output rows, the rig's parameters, the tip
 * loads per step, the pre-drawn sensor noise and the state to continue from.
 *
 *   sil_plant_t p;
 *   const char *why;
 *   size_t used = sil_plant_load(&p, buf, len, &why);   0: not a plan (why says what)
 *   sil_plant_read(&p, &reading);                        the SENSORS reading of now
 *   sil_plant_step(&p, volts);                           one control period with volts held
 *   p.y[SIL_TIP] ...                                     outputs after the step
 *   sil_plant_free(&p);
 *
 * Work per step is bounded: substeps x (n^2 + 5 n) multiply-adds plus a few rows of n. */
#ifndef FLEXARM_SIL_PLANT_STEP_H
#define FLEXARM_SIL_PLANT_STEP_H

#include <stddef.h>
#include <stdint.h>

/* Outputs y, in rig.OUTPUTS order. SIL_MOTOR is the motor-side travel the encoder counts. */
enum { SIL_TIP, SIL_BASE, SIL_POINT, SIL_STRAIN, SIL_WRIST_FORCE, SIL_WRIST_MOMENT, SIL_MOTOR, SIL_NOUT };
/* Inputs w of every system, in plant.RIG_INPUTS order. */
enum { SIL_W_DRIVE, SIL_W_TIP_FORCE, SIL_W_TIP_MOMENT, SIL_W_CARRIAGE, SIL_W_PAIR, SIL_NW };
#define SIL_SYSTEMS 4         /* (current-driven, in the dead band): index cur + 2 gap */
#define SIL_LATENCY_MAX 64u   /* [rig] latency_steps' bound in the config */

typedef struct {
    int32_t encoder_counts; /* INT32_MIN: beyond any count (the node sends the invalid code) */
    double root_strain, tip_force, tip_moment;
} sil_reading_t;

typedef struct {
    const double *Ad, *Bd, *Ds; /* n x n, n x SIL_NW, SIL_NOUT x SIL_NW */
    double g;                   /* carriage velocity after a (sub-)step per newton held on it */
} sil_system_t;

typedef struct {
    /* the plan */
    uint32_t n, substeps, nloads, nnoise, latency;
    int linear, friction, current_limit, backlash;
    int32_t current_index; /* of the armature current in x (L > 0), else -1 */
    double supply, resistance, emf, i_max, i_scale, coulomb, stat, stiffness, drive_damping,
        half_backlash, count_length, noise_sd[3], encoder_gain, strain_gain, strain_offset,
        force_offset, moment_offset;
    const double *C, *row_vc, *row_vm, *row_d, *row_dv, *F, *M, *noise;
    sil_system_t sys[SIL_SYSTEMS];
    int present[SIL_SYSTEMS]; /* 1 when the plan has that system */
    /* the state */
    double *x, *xn;
    double y[SIL_NOUT], w[SIL_NW];
    int last;  /* system of the last (sub-)step */
    int stuck; /* the carriage is held by static friction */
    uint32_t k, draws;
    sil_reading_t ring[SIL_LATENCY_MAX + 1u];
    uint32_t ring_count, ring_head; /* readings buffered; index of the oldest */
    double *mem;                    /* everything above that points into it */
} sil_plant_t;

/* The plant part of a plan at buf (len bytes). Returns the bytes it used (the part may be
 * followed by more), or 0 with *why naming the problem (the plant is then freed). */
size_t sil_plant_load(sil_plant_t *p, const void *buf, size_t len, const char **why);
void sil_plant_free(sil_plant_t *p);

/* One control period with `volts` (clipped at the supply) and this step's tip loads held. */
void sil_plant_step(sil_plant_t *p, double volts);

/* The reading the firmware gets now (noise drawn now, delivered `latency` readings later).
 * Returns 0, or -1 when the plan's pre-drawn noise is used up (rd untouched). */
int sil_plant_read(sil_plant_t *p, sil_reading_t *rd);

#endif
