#include "drive.h"

float fa_drive_volts_per_newton(const fa_model_t *m)
{
    return m->R * m->r1 / m->K_tau;
}

float fa_drive_volts(const fa_model_t *m, float f, float xb_dot)
{
    return fa_drive_volts_per_newton(m) * f + (m->K_b / m->r1) * xb_dot;
}

float fa_drive_force(const fa_model_t *m, float volts, float xb_dot)
{
    return (volts - (m->K_b / m->r1) * xb_dot) / fa_drive_volts_per_newton(m);
}

static float clamp(float v, float lim)
{
    return v > lim ? lim : (v < -lim ? -lim : v);
}

float fa_drive_limit(fa_drive_t *d, const fa_model_t *m, float volts, float dt)
{
    float v = clamp(volts, m->supply_V);
    d->volts += clamp(v - d->volts, m->slew_V_per_s * dt);
    return d->volts;
}

void fa_drive_off(fa_drive_t *d)
{
    d->volts = 0.0f;
}
