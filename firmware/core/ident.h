/* IDENT mode: the identification run of fa_tables.h. A bounded excitation on the armature
 * voltage (the IDENT table, one period of a multisine the host designed, played
 * ident_periods times), then a pause at 0 V (the beam's vibration decays), then a slow voltage
 * ramp for the friction (0 -> +peak -> -peak -> 0),
 * while a weak PD on the encoder holds the carriage near its start position. Everything is
 * O(1) per step: the excitation is a table row (no sine is evaluated on the target), the
 * ramp integer arithmetic on the step count. */
#ifndef FLEXARM_IDENT_H
#define FLEXARM_IDENT_H

#include "fa_tables.h"
#include "streamer.h"

typedef struct {
    fa_stream_t excitation; /* the IDENT table                                  */
    uint32_t rows;          /* samples of one excitation period                 */
    uint32_t excite_steps;  /* K = ident_periods * rows                         */
    uint32_t pause;         /* P: steps at 0 V before the ramp                  */
    uint32_t quarter;       /* Q: steps of a quarter of the ramp (0: no ramp)   */
    float ramp_step_V;      /* d = peak / Q                                     */
} fa_ident_t;

/* Steps of a quarter ramp, round(peak / (rate * period)), as a float before any cast (the
 * boot check bounds it; 0 when the peak is 0). */
float fa_ident_quarter(const fa_model_t *m, float period_s);

/* Steps of the pause, round(ident_pause_s / period), as a float before any cast. */
float fa_ident_pause(const fa_model_t *m, float period_s);

/* Bind a checked IDENT table and MODEL (the boot check has bounded K + P + 4Q). */
void fa_ident_init(fa_ident_t *id, const fa_table_t *table, const fa_model_t *m, float period_s);

/* First run step after the schedule: K + P + 4Q. */
uint32_t fa_ident_end_step(const fa_ident_t *id);

/* The open-loop part e[k] of run step k (excitation, ramp, then 0 V). */
float fa_ident_excitation(const fa_ident_t *id, uint32_t run_step);

/* The command before clamp and slew: e[k] - kp (x_b - x_start) - kd xb_dot. */
float fa_ident_volts(const fa_ident_t *id, const fa_model_t *m, uint32_t run_step, float x_b,
                     float x_start, float xb_dot);

#endif
