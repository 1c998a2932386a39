#include "tablecheck.h"

#include <stdint.h>
#include <string.h>

#include "crc32.h"
#include "finite.h"
#include "ident.h"
#include "protocol.h"

uint32_t fa_table_expected_cols(uint32_t id)
{
    switch (id) {
    case FA_TABLE_U_FF: return 1u;
    case FA_TABLE_W_B_REF: return 1u;
    case FA_TABLE_Y_REF: return 3u;
    case FA_TABLE_CORRECTION: return 1u;
    case FA_TABLE_MODEL: return 1u;
    case FA_TABLE_IDENT: return 1u;
    default: return 0u;
    }
}

const char *fa_table_expected_units(uint32_t id)
{
    switch (id) {
    case FA_TABLE_U_FF: return "V";
    case FA_TABLE_W_B_REF: return "m";
    case FA_TABLE_Y_REF: return "m,m/s,m/s^2";
    case FA_TABLE_CORRECTION: return "m";
    case FA_TABLE_MODEL: return "SI";
    case FA_TABLE_IDENT: return "V";
    default: return NULL;
    }
}

const char *fa_table_reason_name(fa_table_reason_t r)
{
    static const char *const names[FA_TR_COUNT] = {
        "none", "list", "region", "magic", "schema", "id", "duplicate", "missing", "format",
        "shape", "size", "crc", "period", "t0", "scale", "units", "hash", "nonfinite", "model",
        "model_period", "supply", "ident",
    };
    return (unsigned)r < (unsigned)FA_TR_COUNT ? names[r] : "?";
}

static int positive(float x)
{
    return fa_isfinite(x) && x > 0.0f;
}

static uint32_t float_bits(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

static uint8_t *put_le(uint8_t *p, uint32_t v, unsigned bytes)
{
    for (unsigned i = 0; i < bytes; ++i) *p++ = (uint8_t)(v >> (8u * i));
    return p;
}

uint32_t fa_table_crc(const fa_table_t *t, size_t data_bytes)
{
    uint8_t h[56];
    uint8_t *p = h;
    p = put_le(p, t->magic, 4u);
    p = put_le(p, t->schema, 2u);
    p = put_le(p, t->format, 2u);
    p = put_le(p, t->id, 4u);
    p = put_le(p, t->rows, 4u);
    p = put_le(p, t->cols, 4u);
    p = put_le(p, float_bits(t->period_s), 4u);
    p = put_le(p, float_bits(t->t0_s), 4u);
    p = put_le(p, float_bits(t->scale), 4u);
    memcpy(p, t->units, sizeof t->units);
    p += sizeof t->units;
    memcpy(p, t->config_hash, sizeof t->config_hash);
    return fa_crc32(fa_crc32(0u, h, sizeof h), t->data, data_bytes);
}

/* [p, p + bytes) inside the region (no region: anything goes). Integer compares, no overflow. */
static int inside(const fa_table_region_t *region, const void *p, uint32_t bytes)
{
    uintptr_t a, lo, hi;
    if (region == NULL) return 1;
    a = (uintptr_t)p;
    lo = (uintptr_t)region->start;
    hi = (uintptr_t)region->end;
    return a >= lo && a <= hi && (uintptr_t)bytes <= hi - a;
}

static uint32_t element_bytes(const fa_table_t *t)
{
    return t->format == FA_FORMAT_Q15 ? 2u : 4u;
}

static fa_table_reason_t refuse(fa_table_set_t *set, fa_table_reason_t r, uint32_t id)
{
    set->reason = r;
    set->reason_id = id;
    return r;
}

/* Everything needed before the data may be read: where it is, what it is, how big. */
static fa_table_reason_t check_structure(const fa_table_t *t, const fa_table_region_t *region)
{
    uint32_t cols;
    if (t->magic != FA_TABLE_MAGIC) return FA_TR_MAGIC;
    if (t->schema != FA_TABLE_SCHEMA) return FA_TR_SCHEMA;
    cols = fa_table_expected_cols(t->id);
    if (cols == 0u) return FA_TR_ID;
    if (t->format != FA_FORMAT_F32 && t->format != FA_FORMAT_Q15) return FA_TR_FORMAT;
    if (t->id == FA_TABLE_MODEL) { /* one column of FA_MODEL_FLOATS values, float32 */
        if (t->format != FA_FORMAT_F32) return FA_TR_FORMAT;
        if (t->rows != (uint32_t)FA_MODEL_FLOATS || t->cols != 1u) return FA_TR_SHAPE;
    } else if (t->cols != cols || t->rows < 1u || t->rows > FA_TABLE_MAX_ROWS) {
        return FA_TR_SHAPE;
    }
    /* rows <= 2^24, cols <= 3, 4 bytes: the product fits 32 bits */
    if (t->rows * t->cols * element_bytes(t) > FA_TABLE_MAX_BYTES) return FA_TR_SIZE;
    if (t->data == NULL || !inside(region, t->data, t->rows * t->cols * element_bytes(t))) {
        return FA_TR_REGION;
    }
    return FA_TR_NONE;
}

static int units_are(const fa_table_t *t, const char *want)
{
    size_t n = strlen(want);
    if (memcmp(t->units, want, n) != 0) return 0;
    for (size_t k = n; k < sizeof t->units; ++k) {
        if (t->units[k] != '\0') return 0;
    }
    return 1;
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

/* Fields the CRC has vouched for: each table alone, then the set's agreement. */
static fa_table_reason_t check_contents(const fa_table_t *t, const fa_table_t *first)
{
    if (!(t->period_s >= FA_PERIOD_MIN_S && t->period_s <= FA_PERIOD_MAX_S)) return FA_TR_PERIOD;
    if (t->period_s != first->period_s) return FA_TR_PERIOD;
    /* 0 <= t0 and t0 / period + rows <= FA_RUN_STEPS_MAX, in float before any cast */
    if (!(t->t0_s >= 0.0f && t->t0_s / t->period_s <= (float)(FA_RUN_STEPS_MAX - t->rows))) {
        return FA_TR_T0;
    }
    if (t->t0_s != first->t0_s) return FA_TR_T0;
    if (t->format == FA_FORMAT_Q15 ? !positive(t->scale) : t->scale != 1.0f) return FA_TR_SCALE;
    if (!units_are(t, fa_table_expected_units(t->id))) return FA_TR_UNITS;
    if (memcmp(t->config_hash, first->config_hash, sizeof t->config_hash) != 0) return FA_TR_HASH;
    if (!values_are_finite(t)) return FA_TR_NONFINITE;
    return FA_TR_NONE;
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
    if (m->ident_kp < 0.0f || m->ident_kd < 0.0f || !positive(m->ident_travel_max)) return 0;
    if (!(m->ident_periods >= 1.0f && m->ident_periods <= (float)FA_RUN_STEPS_MAX)) return 0;
    if ((float)(uint32_t)m->ident_periods != m->ident_periods) return 0;
    if (!(m->ident_ramp_peak_V >= 0.0f && m->ident_ramp_peak_V <= m->supply_V)) return 0;
    if (!positive(m->ident_ramp_rate_V_per_s)) return 0;
    if (!(m->ident_pause_s >= 0.0f)) return 0;
    return 1;
}

/* The IDENT schedule K + P + 4Q within FA_RUN_STEPS_MAX (compared in float before any cast:
 * each term is at most 2^24 there, so the sum is exact enough and the casts in fa_ident_init
 * are in range), every excitation value within the supply: the largest stored magnitude, found in
 * one pass over the raw values (Q15: scale * max |raw| / 32768, as the streamer scales it). */
static int ident_fits(const fa_table_t *t, const fa_model_t *m)
{
    float quarter = fa_ident_quarter(m, t->period_s), steps = (float)FA_RUN_STEPS_MAX, peak = 0.0f;
    float pause = fa_ident_pause(m, t->period_s);
    if (!(quarter <= 0.25f * steps) || !(pause <= steps)) return 0;
    if (!(m->ident_periods * (float)t->rows + (float)(uint32_t)pause + 4.0f * (float)(uint32_t)quarter <= steps)) {
        return 0;
    }
    if (t->format == FA_FORMAT_Q15) {
        const int16_t *raw = (const int16_t *)t->data;
        int32_t top = 0;
        for (uint32_t i = 0; i < t->rows; ++i) {
            int32_t v = raw[i] < 0 ? -(int32_t)raw[i] : (int32_t)raw[i];
            if (v > top) top = v;
        }
        peak = t->scale * (float)top * (1.0f / 32768.0f);
    } else {
        const float *v = (const float *)t->data;
        for (uint32_t i = 0; i < t->rows; ++i) {
            float a = v[i] < 0.0f ? -v[i] : v[i];
            if (a > peak) peak = a;
        }
    }
    return peak <= m->supply_V;
}

static fa_fault_t fault_of(fa_table_reason_t r)
{
    if (r == FA_TR_NONE) return FA_FAULT_NONE;
    return r == FA_TR_CRC ? FA_FAULT_TABLE_CRC : FA_FAULT_TABLE_SCHEMA;
}

static fa_table_reason_t check_set(const fa_table_t *const *list, uint32_t count,
                                   const fa_table_region_t *region, fa_table_set_t *set)
{
    const fa_table_t *first;
    const fa_model_t *m;
    fa_table_reason_t r;
    if (list == NULL || count > FA_TABLE_MAX_LIST) return refuse(set, FA_TR_LIST, 0u);
    for (uint32_t k = 0; k < count; ++k) {
        const fa_table_t *t = list[k];
        if (t == NULL) return refuse(set, FA_TR_LIST, 0u);
        if (!inside(region, t, (uint32_t)sizeof *t)) return refuse(set, FA_TR_REGION, 0u);
        r = check_structure(t, region);
        /* the id names a table of ours once magic, schema and id have passed */
        if (r != FA_TR_NONE) {
            return refuse(set, r, (r == FA_TR_MAGIC || r == FA_TR_SCHEMA || r == FA_TR_ID) ? 0u : t->id);
        }
        if (set->by_id[t->id] != NULL) return refuse(set, FA_TR_DUPLICATE, t->id);
        set->by_id[t->id] = t;
    }
    for (uint32_t id = 1; id <= FA_TABLE_COUNT; ++id) {
        if (set->by_id[id] == NULL) return refuse(set, FA_TR_MISSING, id);
    }
    for (uint32_t id = 1; id <= FA_TABLE_COUNT; ++id) {
        const fa_table_t *t = set->by_id[id];
        if (fa_table_crc(t, (size_t)t->rows * t->cols * element_bytes(t)) != t->crc32) {
            return refuse(set, FA_TR_CRC, id);
        }
    }
    first = set->by_id[FA_TABLE_Y_REF]; /* the loop's grid */
    for (uint32_t id = 1; id <= FA_TABLE_COUNT; ++id) {
        r = check_contents(set->by_id[id], first);
        if (r != FA_TR_NONE) return refuse(set, r, id);
    }
    m = (const fa_model_t *)set->by_id[FA_TABLE_MODEL]->data;
    if (!fa_model_is_sane(m)) return refuse(set, FA_TR_MODEL, FA_TABLE_MODEL);
    if (m->period_s != first->period_s) return refuse(set, FA_TR_MODEL_PERIOD, FA_TABLE_MODEL);
    if (m->supply_V > FA_COMMAND_VOLTS_MAX) return refuse(set, FA_TR_SUPPLY, FA_TABLE_MODEL);
    if (!ident_fits(set->by_id[FA_TABLE_IDENT], m)) return refuse(set, FA_TR_IDENT, FA_TABLE_IDENT);
    return FA_TR_NONE;
}

fa_fault_t fa_tables_check(const fa_table_t *const *list, uint32_t count,
                           const fa_table_region_t *region, fa_table_set_t *set)
{
    fa_table_reason_t r;
    for (uint32_t id = 0; id <= FA_TABLE_COUNT; ++id) set->by_id[id] = NULL;
    set->reason = FA_TR_NONE;
    set->reason_id = 0u;
    r = check_set(list, count, region, set);
    if (r != FA_TR_NONE) {
        for (uint32_t id = 0; id <= FA_TABLE_COUNT; ++id) set->by_id[id] = NULL;
    }
    return fault_of(r);
}
