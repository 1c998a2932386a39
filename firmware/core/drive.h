/* Drive: carriage force <-> armature voltage through the DC motor and rack, with back-EMF,
 *   volts = (R r1 / K_tau) f + (K_b / r1) x_b'
 * (armature current i = (V - K_b x_b'/r1) / R, force K_tau i / r1), then clamp to +/- supply
 * and slew limit. */
#ifndef FLEXARM_DRIVE_H
#define FLEXARM_DRIVE_H

#include "fa_tables.h"

typedef struct {
    float volts; /* last output (V) */
} fa_drive_t;

/* R r1 / K_tau: static volts per newton of carriage force. */
float fa_drive_volts_per_newton(const fa_model_t *m);

/* Armature voltage that gives force f at carriage speed xb_dot. */
float fa_drive_volts(const fa_model_t *m, float f, float xb_dot);

/* Carriage force that armature voltage volts gives at carriage speed xb_dot. */
float fa_drive_force(const fa_model_t *m, float volts, float xb_dot);

/* Clamp to +/- supply_V, then move from the last output by at most slew_V_per_s * dt. */
float fa_drive_limit(fa_drive_t *d, const fa_model_t *m, float volts, float dt);

/* Output 0 V at once (fault, idle), without slew limit. */
void fa_drive_off(fa_drive_t *d);

#endif
