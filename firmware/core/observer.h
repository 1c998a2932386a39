/* State observer of the MODEL table, current-estimator form:
 *   x- = A x^ + B f + E w        (f, w: force and tip loads of the previous step)
 *   x^ = x- + L (z - C x-)       (z: encoder travel and root strain of this step)
 * plus the lambda-output estimate y^ = cy . q^, y'^ = cy . q'^. Work O((2n)^2) per step. */
#ifndef FLEXARM_OBSERVER_H
#define FLEXARM_OBSERVER_H

#include <stddef.h>

#include "fa_tables.h"

typedef struct {
    float x[FA_MODEL_MAX_STATE];  /* estimate x^ = [q; q'] */
    float f_prev;                 /* carriage force applied since the last update (N) */
    float w_prev[FA_MODEL_LOADS]; /* tip loads measured at the last update */
    uint32_t n;                   /* generalized coordinates, 1 + N */
} fa_observer_t;

/* Start from rest at carriage position x_b with loads w (mode amplitudes zero). */
void fa_observer_reset(fa_observer_t *o, const fa_model_t *m, uint32_t n, float x_b,
                       const float w[FA_MODEL_LOADS]);

/* One step: predict with the last force and loads, then correct with z when z != NULL. */
void fa_observer_update(fa_observer_t *o, const fa_model_t *m, const float *z,
                        const float w[FA_MODEL_LOADS]);

/* Remember the force applied from now until the next update. */
void fa_observer_set_force(fa_observer_t *o, float f);

/* lambda-output estimate: returns y^, writes y'^. */
float fa_observer_output(const fa_observer_t *o, const fa_model_t *m, float *ydot);

#endif
