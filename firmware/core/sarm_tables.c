#include "sarm_tables.h"

#include <string.h>

#include "finite.h"

const char *fa_joint_reason_name(fa_joint_reason_t r)
{
    static const char *const names[FA_JR_COUNT] = {
        "none", "list", "region", "magic", "schema", "id", "duplicate", "missing", "format",
        "shape", "size", "crc", "period", "t0", "scale", "units", "hash", "nonfinite", "limits",
        "jump",
    };
    return (unsigned)r < (unsigned)FA_JR_COUNT ? names[r] : "?";
}

float fa_joint_value(const fa_table_t *t, uint32_t i)
{
    if (t->format == FA_FORMAT_Q15) {
        return t->scale * (float)((const int16_t *)t->data)[i] * (1.0f / 32768.0f);
    }
    return ((const float *)t->data)[i];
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

static uint32_t data_bytes(const fa_table_t *t)
{
    /* rows <= 2^24, cols <= 8, 4 bytes: fits 32 bits (checked before this is called) */
    return t->rows * t->cols * (t->format == FA_FORMAT_Q15 ? 2u : 4u);
}

static fa_joint_reason_t refuse(fa_joint_set_t *set, fa_joint_reason_t r, uint32_t id)
{
    set->reason = r;
    set->reason_id = id;
    return r;
}

static int is_joint_id(uint32_t id)
{
    return id >= (uint32_t)FA_JOINT_TABLE_FIRST
           && id < (uint32_t)FA_JOINT_TABLE_FIRST + (uint32_t)FA_JOINT_TABLE_COUNT;
}

/* Everything needed before the data may be read. */
static fa_joint_reason_t check_structure(const fa_table_t *t, const fa_table_region_t *region)
{
    if (t->magic != FA_TABLE_MAGIC) return FA_JR_MAGIC;
    if (t->schema != FA_TABLE_SCHEMA) return FA_JR_SCHEMA;
    if (!is_joint_id(t->id)) return FA_JR_ID;
    if (t->format != FA_FORMAT_F32 && t->format != FA_FORMAT_Q15) return FA_JR_FORMAT;
    if (t->cols < 1u || t->cols > FA_JOINT_MAX) return FA_JR_SHAPE;
    if (t->id == FA_TABLE_JOINT_LIMITS ? t->rows != 1u
                                       : (t->rows < 1u || t->rows > FA_TABLE_MAX_ROWS)) {
        return FA_JR_SHAPE;
    }
    if (data_bytes(t) > FA_TABLE_MAX_BYTES) return FA_JR_SIZE;
    if (t->data == NULL || !inside(region, t->data, data_bytes(t))) return FA_JR_REGION;
    return FA_JR_NONE;
}

/* One 'r' or 'm' per joint, then NUL to the end. */
static int units_are_joints(const fa_table_t *t)
{
    for (uint32_t k = 0; k < sizeof t->units; ++k) {
        char c = t->units[k];
        if (k < t->cols ? (c != 'r' && c != 'm') : c != '\0') return 0;
    }
    return 1;
}

static fa_joint_reason_t check_contents(const fa_table_t *t, const fa_table_t *first)
{
    if (!(t->period_s >= FA_PERIOD_MIN_S && t->period_s <= FA_PERIOD_MAX_S)) return FA_JR_PERIOD;
    if (t->period_s != first->period_s) return FA_JR_PERIOD;
    if (!(t->t0_s >= 0.0f && t->t0_s / t->period_s <= (float)(FA_RUN_STEPS_MAX - t->rows))) {
        return FA_JR_T0;
    }
    if (t->t0_s != first->t0_s) return FA_JR_T0;
    if (t->format == FA_FORMAT_Q15 ? !(fa_isfinite(t->scale) && t->scale > 0.0f)
                                   : t->scale != 1.0f) {
        return FA_JR_SCALE;
    }
    if (t->cols != first->cols) return FA_JR_SHAPE;
    if (!units_are_joints(t) || memcmp(t->units, first->units, sizeof t->units) != 0) {
        return FA_JR_UNITS;
    }
    if (memcmp(t->config_hash, first->config_hash, sizeof t->config_hash) != 0) return FA_JR_HASH;
    for (uint32_t i = 0; i < t->rows * t->cols; ++i) {
        if (!fa_isfinite(fa_joint_value(t, i))) return FA_JR_NONFINITE;
    }
    return FA_JR_NONE;
}

/* No row steps by more than its joint's bound. */
static int steps_within(const fa_table_t *t, const fa_table_t *limits)
{
    for (uint32_t k = 1; k < t->rows; ++k) {
        for (uint32_t j = 0; j < t->cols; ++j) {
            float d = fa_joint_value(t, k * t->cols + j) - fa_joint_value(t, (k - 1u) * t->cols + j);
            if (!(d <= fa_joint_value(limits, j) && -d <= fa_joint_value(limits, j))) return 0;
        }
    }
    return 1;
}

static fa_joint_reason_t check_set(const fa_table_t *const *list, uint32_t count,
                                   const fa_table_region_t *region, fa_joint_set_t *set)
{
    const fa_table_t *sp, *lim;
    fa_joint_reason_t r;
    if (list == NULL || count > FA_TABLE_MAX_LIST) return refuse(set, FA_JR_LIST, 0u);
    for (uint32_t k = 0; k < count; ++k) {
        const fa_table_t *t = list[k];
        uint32_t slot;
        if (t == NULL) return refuse(set, FA_JR_LIST, 0u);
        if (!inside(region, t, (uint32_t)sizeof *t)) return refuse(set, FA_JR_REGION, 0u);
        r = check_structure(t, region);
        if (r != FA_JR_NONE) {
            return refuse(set, r, (r == FA_JR_MAGIC || r == FA_JR_SCHEMA || r == FA_JR_ID) ? 0u : t->id);
        }
        slot = t->id - (uint32_t)FA_JOINT_TABLE_FIRST;
        if (set->by_id[slot] != NULL) return refuse(set, FA_JR_DUPLICATE, t->id);
        set->by_id[slot] = t;
    }
    for (uint32_t s = 0; s < (uint32_t)FA_JOINT_TABLE_COUNT; ++s) {
        if (set->by_id[s] == NULL) return refuse(set, FA_JR_MISSING, s + (uint32_t)FA_JOINT_TABLE_FIRST);
    }
    for (uint32_t s = 0; s < (uint32_t)FA_JOINT_TABLE_COUNT; ++s) {
        const fa_table_t *t = set->by_id[s];
        if (fa_table_crc(t, data_bytes(t)) != t->crc32) return refuse(set, FA_JR_CRC, t->id);
    }
    sp = set->by_id[FA_TABLE_JOINT_SETPOINT - FA_JOINT_TABLE_FIRST];
    lim = set->by_id[FA_TABLE_JOINT_LIMITS - FA_JOINT_TABLE_FIRST];
    for (uint32_t s = 0; s < (uint32_t)FA_JOINT_TABLE_COUNT; ++s) {
        r = check_contents(set->by_id[s], sp);
        if (r != FA_JR_NONE) return refuse(set, r, set->by_id[s]->id);
    }
    if (set->by_id[FA_TABLE_JOINT_NOMINAL - FA_JOINT_TABLE_FIRST]->rows != sp->rows) {
        return refuse(set, FA_JR_SHAPE, FA_TABLE_JOINT_NOMINAL);
    }
    for (uint32_t j = 0; j < lim->cols; ++j) {
        if (!(fa_joint_value(lim, j) > 0.0f)) return refuse(set, FA_JR_LIMITS, FA_TABLE_JOINT_LIMITS);
    }
    for (uint32_t s = 0; s < 2u; ++s) { /* SETPOINT and NOMINAL */
        if (!steps_within(set->by_id[s], lim)) return refuse(set, FA_JR_JUMP, set->by_id[s]->id);
    }
    set->joints = sp->cols;
    return FA_JR_NONE;
}

fa_fault_t fa_joint_tables_check(const fa_table_t *const *list, uint32_t count,
                                 const fa_table_region_t *region, fa_joint_set_t *set)
{
    fa_joint_reason_t r;
    memset(set, 0, sizeof *set);
    r = check_set(list, count, region, set);
    if (r != FA_JR_NONE) {
        for (uint32_t s = 0; s < (uint32_t)FA_JOINT_TABLE_COUNT; ++s) set->by_id[s] = NULL;
        set->joints = 0u;
    }
    if (r == FA_JR_NONE) return FA_FAULT_NONE;
    return r == FA_JR_CRC ? FA_FAULT_TABLE_CRC : FA_FAULT_TABLE_SCHEMA;
}
