/* Table streamer: the value of a time table at time t, linearly interpolated between samples,
 * holding the first sample before t0 and the last one after the end, or one row as stored.
 * Stateless and O(cols). */
#ifndef FLEXARM_STREAMER_H
#define FLEXARM_STREAMER_H

#include "fa_tables.h"

typedef struct {
    const fa_table_t *table;
    float inv_period;  /* 1 / period_s */
    float t_end;       /* time of the last sample */
} fa_stream_t;

/* Bind a checked table (period_s > 0, rows >= 1). */
void fa_stream_init(fa_stream_t *s, const fa_table_t *table);

/* Write the table's cols values at time t (s) into out. */
void fa_stream_sample(const fa_stream_t *s, float t, float *out);

/* Write row `row` as stored (no interpolation; the last row past the end) into out. */
void fa_stream_row(const fa_stream_t *s, uint32_t row, float *out);

#endif
