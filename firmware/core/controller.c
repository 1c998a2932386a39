#include "controller.h"

#include <string.h>

#include "finite.h"

static float absf(float x)
{
    return x < 0.0f ? -x : x;
}

static int is_table_fault(fa_fault_t f)
{
    return f == FA_FAULT_TABLE_CRC || f == FA_FAULT_TABLE_SCHEMA;
}

/* Check the tables and bind the streams and the model; on failure the model stays NULL. */
static fa_fault_t bind_tables(fa_ctrl_t *c)
{
    fa_fault_t f = fa_tables_check(c->table_list, c->table_count,
                                   c->region.start != NULL ? &c->region : NULL, &c->tables);
    float t_end;
    c->model = NULL;
    if (f != FA_FAULT_NONE) return f;
    fa_stream_init(&c->s_uff, c->tables.by_id[FA_TABLE_U_FF]);
    fa_stream_init(&c->s_yref, c->tables.by_id[FA_TABLE_Y_REF]);
    fa_stream_init(&c->s_corr, c->tables.by_id[FA_TABLE_CORRECTION]);
    c->model = (const fa_model_t *)c->tables.by_id[FA_TABLE_MODEL]->data;
    c->n = (uint32_t)c->model->n;
    /* the check bounds the period to [FA_PERIOD_MIN_S, FA_PERIOD_MAX_S] (period_us <= 1e5) and
     * t0 / period + rows to FA_RUN_STEPS_MAX, so both casts below are in range */
    c->period_s = c->tables.by_id[FA_TABLE_Y_REF]->period_s;
    c->period_us = (uint32_t)(c->period_s * 1e6f + 0.5f);
    t_end = c->s_yref.t_end;
    if (c->s_uff.t_end > t_end) t_end = c->s_uff.t_end;
    if (c->s_corr.t_end > t_end) t_end = c->s_corr.t_end;
    c->end_step = t_end > 0.0f ? (uint32_t)(t_end / c->period_s) + 1u : 1u;
    fa_ident_init(&c->ident, c->tables.by_id[FA_TABLE_IDENT], c->model, c->period_s);
    c->watchdog_us = (uint64_t)FA_WATCHDOG_PERIODS * c->period_us;
    return FA_FAULT_NONE;
}

void fa_init(fa_ctrl_t *c, const fa_port_t *port, const fa_table_t *const *tables,
             uint32_t count, int lockstep)
{
    fa_init_in(c, port, tables, count, lockstep, NULL);
}

void fa_init_in(fa_ctrl_t *c, const fa_port_t *port, const fa_table_t *const *tables,
                uint32_t count, int lockstep, const fa_table_region_t *region)
{
    memset(c, 0, sizeof *c);
    c->port = *port;
    if (region != NULL) c->region = *region;
    c->table_list = tables;
    c->table_count = count;
    c->lockstep = (uint8_t)(lockstep != 0);
    c->deadline_misses_max = FA_DEADLINE_MISSES_MAX;
    fa_sup_boot(&c->sup, bind_tables(c));
}

static void fault(fa_ctrl_t *c, fa_fault_t cause)
{
    fa_sup_fault(&c->sup, cause);
    fa_drive_off(&c->drive);
}

/* A decoded sensor sample: range checks, then it becomes the latest sample. */
static void accept_sensors(fa_ctrl_t *c, const fa_sensors_t *s)
{
    const fa_model_t *m = c->model;
    float x_b, strain;
    c->have_sensors = 0;
    if (m == NULL) return; /* no usable tables: already in fault */
    if (!s->codes_valid) {
        fault(c, FA_FAULT_SENSOR_RANGE);
        return;
    }
    x_b = (float)s->encoder_counts * m->encoder_m_per_count;
    strain = (float)s->strain_raw * m->strain_per_unit;
    if (!fa_isfinite(x_b) || !fa_isfinite(strain)) {
        fault(c, FA_FAULT_NONFINITE);
        return;
    }
    if (!(absf(x_b) <= m->state_max[0])) {
        fault(c, FA_FAULT_SENSOR_RANGE);
        return;
    }
    c->z[0] = x_b;
    c->z[1] = strain;
    c->w[0] = s->tip_force;
    c->w[1] = s->tip_moment;
    c->have_sensors = 1;
    c->sensors_fresh = 1;
}

/* Whether a clear request may leave the latched fault: tables must check again, a sensor
 * fault needs a valid sample since; the other causes end with the run they stopped. */
static int fault_cause_gone(fa_ctrl_t *c)
{
    fa_fault_t f = c->sup.fault;
    if (is_table_fault(f)) return bind_tables(c) == FA_FAULT_NONE;
    if (f == FA_FAULT_SENSOR_RANGE || f == FA_FAULT_NONFINITE) return c->have_sensors;
    return 1;
}

static void handle_request(fa_ctrl_t *c, uint8_t req, uint8_t mode)
{
    int cause_gone = 1;
    fa_state_t before = c->sup.state;
    if (req == FA_REQ_CLEAR_FAULT && before == FA_STATE_FAULT) cause_gone = fault_cause_gone(c);
    if (!fa_sup_request(&c->sup, (fa_request_t)req, mode, c->have_sensors, cause_gone)) {
        c->rejected_state++;
        return;
    }
    if (c->sup.state == FA_STATE_ARMED && before != FA_STATE_ARMED) {
        fa_observer_reset(&c->obs, c->model, c->n, c->z[0], c->w);
        c->sensors_missed = 0;
        c->command_over_bound = 0;
    } else if (c->sup.state == FA_STATE_RUNNING) {
        c->run_step = 0;
        c->x_start = c->z[0]; /* the IDENT hold keeps the carriage here */
        c->round_carry = 0.0f;
        c->last_step_us = c->port.now_us(c->port.user); /* the watchdog counts from the start */
    }
    if (!fa_sup_driving(&c->sup)) fa_drive_off(&c->drive);
}

/* Wrap-safe "a is after b" for 32-bit step numbers. */
static int after(uint32_t a, uint32_t b)
{
    uint32_t d = a - b;
    return d != 0u && d < 0x80000000u;
}

int fa_on_frame(fa_ctrl_t *c, const fa_frame_t *frame)
{
    fa_rx_t rx;
    fa_proto_decode(frame, &rx);
    switch (rx.kind) {
    case FA_RX_SYNC:
        if (!c->lockstep) {
            c->rejected_state++;
            return 0;
        }
        if (c->have_sync && (!after(rx.sync_step, c->sync_step)
                             || (rx.sync_step - c->sync_step > FA_SYNC_MAX_AHEAD
                                 && fa_sup_active(&c->sup)))) {
            c->rejected_stale++;
            return 0;
        }
        c->have_sync = 1;
        c->sync_step = rx.sync_step;
        return 1;
    case FA_RX_SENSORS:
        if (c->sensors_seen && !fa_seq_is_fresh(c->sensor_seq, rx.sensors.seq)) {
            c->rejected_stale++;
            return 0;
        }
        c->sensors_seen = 1;
        c->sensor_seq = rx.sensors.seq;
        accept_sensors(c, &rx.sensors);
        return 0;
    case FA_RX_CONTROL:
        if (c->have_control_seq && !fa_seq_is_fresh(c->control_seq, rx.control_seq)) {
            c->rejected_stale++;
            return 0;
        }
        c->have_control_seq = 1;
        c->control_seq = rx.control_seq;
        handle_request(c, rx.request, rx.mode);
        return 0;
    case FA_RX_BAD_DLC:
        c->rejected_dlc++;
        return 0;
    case FA_RX_BAD_ID:
    default:
        c->rejected_id++;
        return 0;
    }
}

uint32_t fa_poll(fa_ctrl_t *c, uint32_t max_frames)
{
    uint32_t syncs = 0;
    fa_frame_t f;
    for (uint32_t k = 0; k < max_frames; ++k) {
        if (c->port.recv(c->port.user, &f) != 1) break;
        syncs += (uint32_t)fa_on_frame(c, &f);
    }
    return syncs;
}

/* The command bound (requested volts beyond FA_COMMAND_BOUND_FACTOR * supply for
 * FA_COMMAND_BOUND_STEPS steps is divergent), then clamp and slew. */
static float limit(fa_ctrl_t *c, float requested)
{
    const fa_model_t *m = c->model;
    if (absf(requested) > FA_COMMAND_BOUND_FACTOR * m->supply_V) {
        if (++c->command_over_bound >= FA_COMMAND_BOUND_STEPS) {
            fault(c, FA_FAULT_DIVERGENCE);
            return 0.0f;
        }
    } else {
        c->command_over_bound = 0;
    }
    return fa_drive_limit(&c->drive, m, requested, c->period_s);
}

/* IDENT mode: excitation or ramp plus the hold; the travel from the start bounds the run. */
static float ident_step(fa_ctrl_t *c)
{
    const fa_model_t *m = c->model;
    float requested;
    if (c->run_step >= fa_ident_end_step(&c->ident)) fa_sup_finish(&c->sup);
    requested = fa_ident_volts(&c->ident, m, c->run_step, c->z[0], c->x_start, c->obs.x[c->n]);
    if (c->run_step < fa_ident_end_step(&c->ident)) c->run_step++;
    if (!fa_isfinite(requested)) {
        fault(c, FA_FAULT_NONFINITE);
        return 0.0f;
    }
    if (!(absf(c->z[0] - c->x_start) <= m->ident_travel_max)) {
        fault(c, FA_FAULT_DIVERGENCE);
        return 0.0f;
    }
    return limit(c, requested);
}

/* References, law, divergence checks and limits of one driving step. */
static float drive_step(fa_ctrl_t *c)
{
    const fa_model_t *m = c->model;
    float yref[3], t, target, y_hat, yd_hat, requested;
    if (c->sup.mode == FA_MODE_IDENT) return ident_step(c);
    if (c->run_step >= c->end_step) fa_sup_finish(&c->sup);
    t = (float)c->run_step * c->period_s;
    fa_stream_sample(&c->s_yref, t, yref);
    fa_stream_sample(&c->s_corr, t, &c->ref.corr);
    /* The command is held over [t, t + T]: the mid-step value of the continuous feed-forward
     * is its second-order hold (reading u_ff(t) instead lags it by T/2, about 1e-4 m of tip
     * error on the default move). */
    fa_stream_sample(&c->s_uff, t + 0.5f * c->period_s, &c->ref.u_ff);
    c->ref.y = yref[0];
    c->ref.yd = yref[1];
    c->ref.ydd = yref[2];
    if (c->run_step < c->end_step) c->run_step++;

    requested = fa_law_volts(c->sup.mode, m, &c->obs, &c->ref, c->w);
    if (!fa_isfinite(requested)) {
        fault(c, FA_FAULT_NONFINITE);
        return 0.0f;
    }
    y_hat = fa_observer_output(&c->obs, m, &yd_hat);
    target = c->ref.y + c->ref.corr; /* the tracked lambda-output reference (fa_tables.h) */
    if (!(absf(target - y_hat) <= m->y_err_max)) {
        fault(c, FA_FAULT_DIVERGENCE);
        return 0.0f;
    }
    return limit(c, requested);
}

/* FF mode: the COMMAND's codes (1 mV) carry the requested volts on average. Rounding every step
 * to the nearest code leaves a constant error wherever the feed-forward is constant (after the
 * move, the static balance -R r1 F / K_tau), and nothing in an open loop corrects it: the free
 * carriage integrates it into a drift, g dV t / c_t (1.3e-4 m in 1.5 s for 0.5 mV on the default
 * arm). The rounding error is carried into the next step instead (first-order error feedback):
 * each code stays within one code of its request, and the running sum of the codes within half
 * a code of the sum of the requests. The request plus the carry is clamped to the supply first,
 * so no code passes the supply by more than the nearest-code rounding of every other mode. */
static float carry_rounding(fa_ctrl_t *c, float volts)
{
    const float lim = c->model->supply_V;
    float target = volts + c->round_carry, q;
    if (target > lim) target = lim;
    else if (target < -lim) target = -lim;
    q = fa_proto_volts_of(fa_proto_volts_code(target));
    c->round_carry = target - q;
    return q;
}

/* Estimated state within the MODEL's bounds (NaN counts as non-finite). */
static void check_state(fa_ctrl_t *c)
{
    const fa_model_t *m = c->model;
    for (uint32_t i = 0; i < 2u * c->n; ++i) {
        if (!fa_isfinite(c->obs.x[i])) {
            fault(c, FA_FAULT_NONFINITE);
            return;
        }
        if (absf(c->obs.x[i]) > m->state_max[i]) {
            fault(c, FA_FAULT_DIVERGENCE);
            return;
        }
    }
}

/* Hand one frame to the port; a refusal is counted (STATUS reports it, modulo 16). */
static void send(fa_ctrl_t *c, const fa_frame_t *f)
{
    if (c->port.send(c->port.user, f) != 0) c->send_failures++;
}

static void send_frames(fa_ctrl_t *c)
{
    fa_frame_t f;
    fa_status_t s;
    static const uint8_t no_hash[2] = {0u, 0u};
    fa_proto_command(&f, c->volts, c->command_seq++, c->sensor_seq, c->step);
    send(c, &f);
    c->volts_sent = c->volts;
    s.state = c->sup.state;
    s.mode = c->sup.mode;
    s.fault = c->sup.fault;
    s.step = c->step;
    s.deadline_misses = c->deadline_misses;
    s.rejected_dlc = c->rejected_dlc;
    s.rejected_id = c->rejected_id;
    s.rejected_stale = c->rejected_stale;
    s.rejected_state = c->rejected_state;
    s.send_failures = c->send_failures;
    fa_proto_status(&f, &s);
    send(c, &f);
    if (c->step % FA_HEARTBEAT_STEPS == 1u) {
        const fa_table_t *mt = c->tables.by_id[FA_TABLE_MODEL];
        int ok = c->model != NULL;
        fa_proto_heartbeat(&f, c->sup.state, c->heartbeat_counter++,
                           ok ? c->model->lambda : 0.0f, ok ? c->model->lambda0 : 0.0f,
                           ok ? mt->config_hash : no_hash);
        send(c, &f);
    }
}

void fa_step(fa_ctrl_t *c, uint64_t release_us)
{
    float volts = 0.0f;
    uint64_t now;
    c->step++;
    if (fa_sup_active(&c->sup)) {
        if (c->sensors_fresh) {
            c->sensors_missed = 0;
        } else if (++c->sensors_missed >= FA_SENSOR_TIMEOUT_STEPS) {
            fault(c, FA_FAULT_SENSOR_TIMEOUT);
        }
    }
    if (fa_sup_active(&c->sup)) {
        fa_observer_update(&c->obs, c->model, c->sensors_fresh ? c->z : NULL, c->w);
        check_state(c);
        if (fa_sup_driving(&c->sup)) volts = drive_step(c);
        if (fa_sup_driving(&c->sup) && c->sup.mode == FA_MODE_FEEDFORWARD) volts = carry_rounding(c, volts);
        if (fa_sup_active(&c->sup)) {
            fa_observer_set_force(&c->obs, fa_drive_force(c->model, volts, c->obs.x[c->n]));
        }
    }
    if (!fa_sup_driving(&c->sup)) {
        volts = 0.0f;
        c->round_carry = 0.0f;
        fa_drive_off(&c->drive);
    }
    c->volts = volts;
    c->sensors_fresh = 0;
    send_frames(c);

    if (c->period_us == 0u) return; /* no tables, no period */
    now = c->port.now_us(c->port.user);
    c->last_step_us = now;
    if (now - release_us > (uint64_t)c->period_us) {
        c->deadline_misses++;
        if (++c->deadline_consecutive > c->deadline_misses_max && c->deadline_misses_max != 0u
            && fa_sup_active(&c->sup)) {
            fault(c, FA_FAULT_DEADLINE);
        }
    } else {
        c->deadline_consecutive = 0;
    }
}

int fa_watchdog(fa_ctrl_t *c, uint64_t now_us)
{
    int newly = 0;
    if (c->period_us == 0u) return 0; /* no tables: never driven */
    if (now_us - c->last_step_us <= c->watchdog_us || now_us < c->last_step_us) return 0;
    if (fa_sup_driving(&c->sup)) {
        fault(c, FA_FAULT_WATCHDOG);
        newly = 1;
    }
    if (!newly && c->volts_sent == 0.0f) return 0; /* 0 V is out already: nothing to do */
    fa_drive_off(&c->drive);
    c->volts = 0.0f;
    send_frames(c);
    c->watchdog_trips++;
    return 1;
}

int fa_set_mode(fa_ctrl_t *c, fa_mode_t mode)
{
    return fa_sup_request(&c->sup, FA_REQ_SET_MODE, (uint32_t)mode, 0, 0);
}

void fa_halt(fa_ctrl_t *c)
{
    if (fa_sup_active(&c->sup)) (void)fa_sup_request(&c->sup, FA_REQ_STOP, 0u, 0, 0);
    fa_drive_off(&c->drive);
    c->volts = 0.0f;
    send_frames(c);
}
