#include "streamer.h"

void fa_stream_init(fa_stream_t *s, const fa_table_t *table)
{
    s->table = table;
    s->inv_period = 1.0f / table->period_s;
    s->t_end = table->t0_s + (float)(table->rows - 1u) * table->period_s;
}

/* Value number i of the table, in SI units, whatever its storage format. */
static float value_at(const fa_table_t *t, uint32_t i)
{
    if (t->format == FA_FORMAT_Q15) {
        return t->scale * (float)((const int16_t *)t->data)[i] * (1.0f / 32768.0f);
    }
    return ((const float *)t->data)[i];
}

void fa_stream_sample(const fa_stream_t *s, float t, float *out)
{
    const fa_table_t *tab = s->table;
    uint32_t cols = tab->cols;
    float pos = (t - tab->t0_s) * s->inv_period;
    uint32_t row;
    float frac;
    if (!(pos > 0.0f)) {                      /* before the start (or NaN): first sample */
        row = 0u;
        frac = 0.0f;
    } else if (pos >= (float)(tab->rows - 1u)) { /* at or after the end: hold the last one */
        row = tab->rows - 1u;
        frac = 0.0f;
    } else {
        row = (uint32_t)pos;
        frac = pos - (float)row;
    }
    for (uint32_t c = 0; c < cols; ++c) {
        float a = value_at(tab, row * cols + c);
        out[c] = (frac > 0.0f) ? a + frac * (value_at(tab, (row + 1u) * cols + c) - a) : a;
    }
}

void fa_stream_row(const fa_stream_t *s, uint32_t row, float *out)
{
    const fa_table_t *tab = s->table;
    uint32_t r = row < tab->rows ? row : tab->rows - 1u;
    for (uint32_t c = 0; c < tab->cols; ++c) out[c] = value_at(tab, r * tab->cols + c);
}
