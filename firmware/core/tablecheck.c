#include "tablecheck.h"

#include "crc32.h"
#include "finite.h"

uint32_t fa_table_expected_cols(uint32_t id)
{
    switch (id) {
    case FA_TABLE_U_FF: return 1u;
    case FA_TABLE_W_B_REF: return 1u;
    case FA_TABLE_Y_REF: return 3u;
    case FA_TABLE_CORRECTION: return 1u;
    case FA_TABLE_MODEL: return 1u;
    default: return 0u;
    }
}

static int positive(float x)
{
    return fa_isfinite(x) && x > 0.0f;
}

/* Header fields alone, before the data is touched. */
static int header_is_valid(const fa_table_t *t)
{
    uint32_t cols = fa_table_expected_cols(t->id);
    if (t->magic != FA_TABLE_MAGIC || t->schema != FA_TABLE_SCHEMA || cols == 0u) return 0;
    if (t->format != FA_FORMAT_F32 && t->format != FA_FORMAT_Q15) return 0;
    if (t->data == NULL) return 0;
    if (t->id == FA_TABLE_MODEL) { /* one column of FA_MODEL_FLOATS values, float32 */
        return t->rows == (uint32_t)FA_MODEL_FLOATS && t->cols == 1u && t->format == FA_FORMAT_F32;
    }
    if (t->cols != cols || t->rows < 1u || t->rows > FA_TABLE_MAX_ROWS) return 0;
    if (t->format == FA_FORMAT_Q15 && !positive(t->scale)) return 0;
    return positive(t->period_s) && fa_isfinite(t->t0_s);
}

static uint32_t data_bytes(const fa_table_t *t)
{
    return t->rows * t->cols * (t->format == FA_FORMAT_Q15 ? 2u : 4u);
}

static int values_are_finite(const fa_table_t *t)
{
    if (t->format == FA_FORMAT_F32) {
        const float *v = (const float *)t->data;
        for (uint32_t i = 0; i < t->rows * t->cols; ++i) {
            if (!fa_isfinite(v[i])) return 0;
        }
    }
    return 1;
}

int fa_model_is_sane(const fa_model_t *m)
{
    const float *all = (const float *)m;
    uint32_t n;
    for (uint32_t i = 0; i < FA_MODEL_FLOATS; ++i) {
        if (!fa_isfinite(all[i])) return 0;
    }
    if (!(m->n >= 1.0f && m->n <= (float)FA_MODEL_MAX_N)) return 0;
    n = (uint32_t)m->n;
    if ((float)n != m->n) return 0;
    if (!positive(m->R) || !positive(m->K_tau) || !positive(m->K_b) || !positive(m->r1)) return 0;
    if (!positive(m->supply_V) || !positive(m->slew_V_per_s) || !positive(m->y_err_max)) return 0;
    if (!positive(m->encoder_m_per_count) || !positive(m->strain_per_unit)) return 0;
    if (m->by == 0.0f || m->Kp < 0.0f || m->Kd < 0.0f) return 0;
    for (uint32_t i = 0; i < 2u * n; ++i) {
        if (!positive(m->state_max[i])) return 0;
    }
    return 1;
}

fa_fault_t fa_tables_check(const fa_table_t *const *list, uint32_t count, fa_table_set_t *set)
{
    const uint8_t *hash = NULL;
    for (uint32_t id = 0; id <= FA_TABLE_COUNT; ++id) set->by_id[id] = NULL;
    if (list == NULL || count > FA_TABLE_MAX_LIST) return FA_FAULT_TABLE_SCHEMA;
    for (uint32_t k = 0; k < count; ++k) {
        const fa_table_t *t = list[k];
        if (t == NULL || !header_is_valid(t) || set->by_id[t->id] != NULL) return FA_FAULT_TABLE_SCHEMA;
        if (hash == NULL) hash = t->config_hash;
        for (uint32_t b = 0; b < sizeof t->config_hash; ++b) {
            if (t->config_hash[b] != hash[b]) return FA_FAULT_TABLE_SCHEMA;
        }
        set->by_id[t->id] = t;
    }
    for (uint32_t id = 1; id <= FA_TABLE_COUNT; ++id) {
        if (set->by_id[id] == NULL) return FA_FAULT_TABLE_SCHEMA;
    }
    for (uint32_t id = 1; id <= FA_TABLE_COUNT; ++id) {
        const fa_table_t *t = set->by_id[id];
        if (fa_crc32(0u, t->data, data_bytes(t)) != t->crc32) return FA_FAULT_TABLE_CRC;
    }
    for (uint32_t id = 1; id <= FA_TABLE_COUNT; ++id) {
        if (!values_are_finite(set->by_id[id])) return FA_FAULT_TABLE_SCHEMA;
    }
    if (!fa_model_is_sane((const fa_model_t *)set->by_id[FA_TABLE_MODEL]->data)) {
        return FA_FAULT_TABLE_SCHEMA;
    }
    return FA_FAULT_NONE;
}
