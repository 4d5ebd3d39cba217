/* ot_lcm_codec.h: the LCM messages of the bench as the records of ot_msg.h and back, without a
 * bus: sensors_t, run_control_t, path_t and plan_t in; actuators_t, telemetry_t and firmware_facts_t out. The LCM link and
 * the SIL link (the firmware in the plant's process) share it, so both convert alike.
 * Formats: the messages' SI doubles and Q11.20 fields, rounded to the records' integers. */
#ifndef OT_LCM_CODEC_H
#define OT_LCM_CODEC_H

#include <stdint.h>

#include "ot_msg.h"
#include "ot_protocol.h"

/* The channels a codec takes, by the suffix after the run's prefix. */
typedef enum { OT_LCM_SENSORS = 0, OT_LCM_RUN, OT_LCM_PATH, OT_LCM_PLAN } ot_lcm_in_t;

typedef struct {
    ot_msg_t msg; /* the message the last ot_lcm_codec_put produced */
    int have_msg;
    uint32_t refused; /* messages refused before decoding: wrong size or length fields */
    /* A path_t becomes PATH_BEGIN, one PATH_SEGMENT each, PATH_END, handed out in turn. */
    ot_msg_path_segment_t seg[OT_PATH_MAX_SEGMENTS];
    int32_t path_n;    /* segments held in seg[] */
    int32_t path_next; /* -1: begin is due; path_n: end is due; -2: nothing pending */
    uint64_t path_session;
    /* A plan_t becomes PLAN_BEGIN, chunks of OT_PLAN_CHUNK_RATES rates, PLAN_END, in turn. */
    int32_t plan_rate[OT_PLAN_MAX_KNOTS];
    int32_t plan_n; /* knots announced */
    int64_t plan_knot_us;
    uint32_t plan_crc;
    int32_t plan_next; /* -1: begin is due; >= 0: the next knot; -2: nothing pending */
    uint64_t plan_session;
    uint64_t session;   /* stamped on every message encoded */
    int session_pinned; /* else the session of the last run_control_t is stamped */
} ot_lcm_codec_t;

/* Nothing pending, no session pinned. */
void ot_lcm_codec_init(ot_lcm_codec_t *c);

/* The session stamped on every message encoded; unset, that of the last run_control_t. */
void ot_lcm_codec_pin_session(ot_lcm_codec_t *c, uint64_t session);

/* Decodes one raw message of channel `in`, after checking its shape (ot_lcm_check.h): a message
 * whose size or length fields do not add up, or a path of more segments than seg[] holds, is
 * refused, counted, and produces nothing. */
void ot_lcm_codec_put(ot_lcm_codec_t *c, ot_lcm_in_t in, const void *data, uint32_t size);

/* The next record the messages put produced: 1 and *msg, or 0 when there is none. */
int ot_lcm_codec_take(ot_lcm_codec_t *c, ot_msg_t *msg);

/* Encodes the reply into buf (at most max bytes): its size, or a negative number on failure. */
int ot_lcm_codec_actuators(const ot_lcm_codec_t *c, const ot_msg_bridges_t *cmd, uint8_t *buf, int max);
int ot_lcm_codec_telemetry(const ot_lcm_codec_t *c, const ot_msg_telemetry_t *t, uint8_t *buf, int max);
/* firmware_facts_t, stamped with the board's time. */
int ot_lcm_codec_facts(const ot_lcm_codec_t *c, const ot_msg_facts_t *f, int64_t utime_us, uint8_t *buf,
                       int max);

#endif /* OT_LCM_CODEC_H */
