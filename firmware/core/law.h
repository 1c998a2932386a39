/* lambda-output inversion law (De Luca, Lucibello & Ulivi), per mode as fa_tables.h states:
 *   FF    volts = u_ff(t)
 *   LOOP  v = y''_d + Kd (y'_d - y'^) + Kp (y_d + corr - y^)
 *         f = u* = (v - ay . x^ - ew . w) / by,  volts = drive(f)
 *   BOTH  volts = u_ff(t) + (R r1 / K_tau) (Kd (y'_d - y'^) + Kp (y_d + corr - y^)) / by
 * The result is the requested armature voltage before saturation and slew limit. */
#ifndef FLEXARM_LAW_H
#define FLEXARM_LAW_H

#include "fa_tables.h"
#include "observer.h"

typedef enum {
    FA_MODE_FEEDFORWARD = 1,
    FA_MODE_LOOP = 2,
    FA_MODE_BOTH = 3,
    FA_MODE_IDENT = 4 /* identification run (ident.h); the controller drives it, not this law */
} fa_mode_t;

/* References of one step, SI. */
typedef struct {
    float y, yd, ydd; /* lambda-output reference y_d, y'_d, y''_d (m, m/s, m/s^2) */
    float corr;       /* base set-point correction (m), added to y_d in the loop modes */
    float u_ff;       /* voltage feed-forward (V) */
} fa_ref_t;

/* The tracking feedback Kd (y'_d - y'^) + Kp (y_d + corr - y^) (m/s^2). */
float fa_law_feedback(const fa_model_t *m, const fa_ref_t *r, float y_hat, float yd_hat);

/* u*: the carriage force that gives the output acceleration v (De Luca, Lucibello & Ulivi's
 * eq. 1 for the linear model y'' = ay . x + by f + ew . w). */
float fa_law_u_star(const fa_model_t *m, const fa_observer_t *o, float v,
                    const float w[FA_MODEL_LOADS]);

/* Requested armature voltage of the mode (before clamp and slew). */
float fa_law_volts(fa_mode_t mode, const fa_model_t *m, const fa_observer_t *o,
                   const fa_ref_t *r, const float w[FA_MODEL_LOADS]);

#endif
