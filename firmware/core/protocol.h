/* Protocol glue between CAN frames and the core, over the codec that cantools generates from
 * firmware/protocol/flexarm.dbc at build time (flexarm.h/.c in the build folder). Decoding
 * classifies every frame first: unknown, extended, remote or error frames and frames with a
 * DLC other than the DBC's are rejected without touching their payload. */
#ifndef FLEXARM_PROTOCOL_H
#define FLEXARM_PROTOCOL_H

#include "port.h"
#include "supervisor.h"

typedef enum {
    FA_RX_BAD_ID = 0,  /* not a frame the firmware receives */
    FA_RX_BAD_DLC = 1, /* known id, wrong length           */
    FA_RX_SYNC = 2,
    FA_RX_SENSORS = 3,
    FA_RX_CONTROL = 4
} fa_rx_kind_t;

/* A decoded sensor sample: raw codes as sent, loads in SI. */
typedef struct {
    int32_t encoder_counts;
    int32_t strain_raw;
    float tip_force;   /* N   */
    float tip_moment;  /* N m */
    uint8_t seq;
    uint8_t codes_valid; /* 0 when a signal holds the invalid code or lies outside its range */
} fa_sensors_t;

typedef struct {
    fa_rx_kind_t kind;
    uint32_t sync_step;    /* SYNC    */
    fa_sensors_t sensors;  /* SENSORS */
    uint8_t request;       /* CONTROL */
    uint8_t mode;
    uint8_t control_seq;
} fa_rx_t;

/* Fields of a STATUS frame. Counters are sent modulo their signal range. */
typedef struct {
    fa_state_t state;
    fa_mode_t mode;
    fa_fault_t fault;
    uint32_t step;
    uint32_t deadline_misses;
    uint32_t rejected_dlc, rejected_id, rejected_stale, rejected_state;
    uint32_t send_failures;    /* frames the port refused to send */
} fa_status_t;

/* Range of the COMMAND frame's armature_voltage (V), the DBC's [-32.767|32.767]; every value
 * is saturated to it before encoding, and the boot check refuses a supply above it.
 * test_command_range.c checks it against the generated codec's is_in_phys_range. */
#define FA_COMMAND_VOLTS_MAX 32.767f

/* Classify and decode one received frame. */
void fa_proto_decode(const fa_frame_t *frame, fa_rx_t *rx);

/* An 8-bit sequence counter is fresh when it is 1..127 ahead of the last accepted one. */
int fa_seq_is_fresh(uint8_t last, uint8_t now);

/* Encoders: every signal is brought into its DBC range before the codec's cast. volts is
 * saturated to +/- FA_COMMAND_VOLTS_MAX (+/-inf too) and rounded to the nearest code, NaN is
 * sent as 0 V; STATUS codes above their range are sent as the range's top, counters run
 * modulo their signal (the DBC says so) or saturate (deadline_misses); lambda and lambda0
 * saturate to [0, 6.5535], NaN as 0. */
void fa_proto_command(fa_frame_t *frame, float volts, uint8_t seq, uint8_t sensor_seq,
                      uint32_t step);

/* The armature_voltage code of fa_proto_command (exposed for the tests). */
int16_t fa_proto_volts_code(float volts);

/* The volts a code stands for (the codec's decode: code * 1 mV). */
float fa_proto_volts_of(int16_t code);

void fa_proto_status(fa_frame_t *frame, const fa_status_t *s);
void fa_proto_heartbeat(fa_frame_t *frame, fa_state_t state, uint8_t counter, float lambda,
                        float lambda0, const uint8_t config_hash[2]);

#endif
