#include "ident.h"

float fa_ident_quarter(const fa_model_t *m, float period_s)
{
    if (!(m->ident_ramp_peak_V > 0.0f)) return 0.0f;
    return m->ident_ramp_peak_V / (m->ident_ramp_rate_V_per_s * period_s) + 0.5f;
}

float fa_ident_pause(const fa_model_t *m, float period_s)
{
    return m->ident_pause_s / period_s + 0.5f;
}

void fa_ident_init(fa_ident_t *id, const fa_table_t *table, const fa_model_t *m, float period_s)
{
    fa_stream_init(&id->excitation, table);
    id->rows = table->rows;
    id->excite_steps = (uint32_t)m->ident_periods * table->rows;
    id->pause = (uint32_t)fa_ident_pause(m, period_s);
    id->quarter = (uint32_t)fa_ident_quarter(m, period_s);
    id->ramp_step_V = id->quarter > 0u ? m->ident_ramp_peak_V / (float)id->quarter : 0.0f;
}

uint32_t fa_ident_end_step(const fa_ident_t *id)
{
    return id->excite_steps + id->pause + 4u * id->quarter;
}

float fa_ident_excitation(const fa_ident_t *id, uint32_t run_step)
{
    uint32_t j, q = id->quarter;
    float e;
    if (run_step < id->excite_steps) {
        fa_stream_row(&id->excitation, run_step % id->rows, &e);
        return e;
    }
    j = run_step - id->excite_steps;
    if (j < id->pause) return 0.0f;
    j -= id->pause;
    if (j < q) return id->ramp_step_V * (float)j;
    if (j < 3u * q) return id->ramp_step_V * ((float)(2u * q) - (float)j);
    if (j < 4u * q) return id->ramp_step_V * ((float)j - (float)(4u * q));
    return 0.0f;
}

float fa_ident_volts(const fa_ident_t *id, const fa_model_t *m, uint32_t run_step, float x_b,
                     float x_start, float xb_dot)
{
    return fa_ident_excitation(id, run_step) - m->ident_kp * (x_b - x_start) - m->ident_kd * xb_dot;
}
