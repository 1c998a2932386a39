#include "observer.h"

#define NS FA_MODEL_MAX_STATE

void fa_observer_reset(fa_observer_t *o, const fa_model_t *m, uint32_t n, float x_b,
                       const float w[FA_MODEL_LOADS])
{
    (void)m;
    for (uint32_t i = 0; i < NS; ++i) o->x[i] = 0.0f;
    o->x[0] = x_b;
    o->n = n;
    o->f_prev = 0.0f;
    o->w_prev[0] = w[0];
    o->w_prev[1] = w[1];
}

void fa_observer_update(fa_observer_t *o, const fa_model_t *m, const float *z,
                        const float w[FA_MODEL_LOADS])
{
    uint32_t ns = 2u * o->n;
    float xm[NS];
    for (uint32_t i = 0; i < ns; ++i) {
        const float *a = &m->A[i * NS];
        float acc = m->B[i] * o->f_prev + m->E[i * FA_MODEL_LOADS] * o->w_prev[0]
                  + m->E[i * FA_MODEL_LOADS + 1u] * o->w_prev[1];
        for (uint32_t j = 0; j < ns; ++j) acc += a[j] * o->x[j];
        xm[i] = acc;
    }
    if (z != NULL) {
        float r[FA_MODEL_SENSORS];
        for (uint32_t k = 0; k < FA_MODEL_SENSORS; ++k) {
            const float *c = &m->C[k * NS];
            float zp = 0.0f;
            for (uint32_t j = 0; j < ns; ++j) zp += c[j] * xm[j];
            r[k] = z[k] - zp;
        }
        for (uint32_t i = 0; i < ns; ++i) {
            xm[i] += m->L[i * FA_MODEL_SENSORS] * r[0] + m->L[i * FA_MODEL_SENSORS + 1u] * r[1];
        }
    }
    for (uint32_t i = 0; i < ns; ++i) o->x[i] = xm[i];
    o->w_prev[0] = w[0];
    o->w_prev[1] = w[1];
}

void fa_observer_set_force(fa_observer_t *o, float f)
{
    o->f_prev = f;
}

float fa_observer_output(const fa_observer_t *o, const fa_model_t *m, float *ydot)
{
    float y = 0.0f, yd = 0.0f;
    for (uint32_t i = 0; i < o->n; ++i) {
        y += m->cy[i] * o->x[i];
        yd += m->cy[i] * o->x[o->n + i];
    }
    *ydot = yd;
    return y;
}
