#include "law.h"

#include "drive.h"

float fa_law_feedback(const fa_model_t *m, const fa_ref_t *r, float y_hat, float yd_hat)
{
    return m->Kd * (r->yd - yd_hat) + m->Kp * (r->y + r->corr - y_hat);
}

float fa_law_u_star(const fa_model_t *m, const fa_observer_t *o, float v,
                    const float w[FA_MODEL_LOADS])
{
    uint32_t ns = 2u * o->n;
    float drift = m->ew[0] * w[0] + m->ew[1] * w[1];
    for (uint32_t i = 0; i < ns; ++i) drift += m->ay[i] * o->x[i];
    return (v - drift) / m->by;
}

float fa_law_volts(fa_mode_t mode, const fa_model_t *m, const fa_observer_t *o,
                   const fa_ref_t *r, const float w[FA_MODEL_LOADS])
{
    float yd_hat;
    float y_hat;
    if (mode == FA_MODE_FEEDFORWARD) return r->u_ff;
    y_hat = fa_observer_output(o, m, &yd_hat);
    if (mode == FA_MODE_BOTH) {
        return r->u_ff + fa_drive_volts_per_newton(m) * fa_law_feedback(m, r, y_hat, yd_hat) / m->by;
    }
    return fa_drive_volts(m, fa_law_u_star(m, o, r->ydd + fa_law_feedback(m, r, y_hat, yd_hat), w),
                          o->x[o->n]);
}
