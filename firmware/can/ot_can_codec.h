/* ot_can_codec.h: the CAN frames of hil/msg/omnitrack.dbc to and from the records of ot_msg.h,
 * through the generated ot_can pack/unpack, with every control frame's CRC and alive counter
 * checked. Formats: those of the DBC (Q11.20, Q3.28, Q4.11, Q3.12, microseconds, raw counts). */
#ifndef OT_CAN_CODEC_H
#define OT_CAN_CODEC_H

#include "ot_can_frame.h"
#include "ot_msg.h"

/* Words of one path segment in PATH_DATA: duration_us, then 6 coefficients of x, y, theta. */
#define OT_CAN_WORDS_PER_SEGMENT (1u + 3u * OT_PATH_COEFFS)

/* Why a frame was refused; HEARTBEAT.last_refusal carries it. */
typedef enum {
    OT_CAN_REFUSED_NONE = 0,
    OT_CAN_REFUSED_LENGTH = 1, /* the DLC is not the frame's */
    OT_CAN_REFUSED_ID = 2,     /* our node, but no frame we receive */
    OT_CAN_REFUSED_CRC = 3,
    OT_CAN_REFUSED_COUNTER = 4, /* stale alive counter */
    OT_CAN_REFUSED_RANGE = 5,   /* a value out of range, or out of order (ARM before CONFIG) */
    OT_CAN_REFUSED_BOARD = 6,   /* decoded, but the board does not do what it asks (a fault trigger) */
    OT_CAN_REFUSED_REASONS = 7
} ot_can_refusal_t;

typedef struct {
    uint8_t node;       /* 0..OT_CAN_NODE_MAX */
    uint16_t tel_every; /* slow telemetry every N steps; 0: none */
    uint32_t period_us; /* the control period: a sample's time is its step times it */
    uint32_t session;   /* the run's session (low 32 bits), folded into every CRC; 0: none */
    /* receive */
    uint8_t last_counter[32]; /* per command: the last accepted alive counter */
    uint32_t have_counter;    /* bit per command */
    uint8_t cfg_have;         /* bits: CONFIG_A, _B, _C, _D since the last ARM */
    ot_msg_config_t cfg;
    uint16_t cfg_tag;
    uint16_t armed_tag;
    uint8_t armed;
    uint8_t plan_open;
    uint8_t plan_broken; /* a frame was lost or out of order: the plan ends void */
    int32_t plan_n;      /* knots announced */
    int32_t plan_next;   /* the next expected knot */
    uint8_t path_open;
    uint8_t path_broken; /* a chunk was lost or refused: the upload ends void */
    int32_t path_n;
    uint32_t path_crc_expect;
    uint32_t path_crc;
    int32_t next_chunk;
    ot_msg_path_segment_t seg;
    uint8_t have_sample;
    uint8_t last_step;
    int32_t seq;
    uint16_t last_enc[3];
    uint32_t enc[3];
    /* what was refused */
    uint32_t refused;
    uint32_t refused_by[OT_CAN_REFUSED_REASONS];
    uint8_t last_refusal;
    /* transmit */
    uint8_t tx_counter;       /* HEARTBEAT's alive counter */
    uint8_t tel_counter;      /* the TEL_* frames' alive counter, one a frame */
    uint8_t tx_fault_counter; /* FAULT_RECORD's */
} ot_can_codec_t;

void ot_can_codec_init(ot_can_codec_t *c, uint8_t node, uint16_t tel_every, uint32_t period_us);

/* Counts a refusal the link decides on after decoding (OT_CAN_REFUSED_BOARD), as the codec counts
 * its own: HEARTBEAT reports it. */
void ot_can_codec_refuse(ot_can_codec_t *c, ot_can_refusal_t why);

/* The identifiers of every frame this node receives (node_id << 5 | command, in command order),
 * for a controller's hardware filters: at most cap written; returns how many. Any other
 * identifier of the node is refused by ot_can_decode as OT_CAN_REFUSED_ID. */
#define OT_CAN_RECEIVE_IDS_MAX 20u
unsigned ot_can_codec_receive_ids(const ot_can_codec_t *c, uint16_t *ids, unsigned cap);

/* A frame from the bus. Returns 1 with *msg when the frame completes a message, else 0: another
 * node's frame, a part of a configuration or path, or a refused frame (counted, not acted on).
 * SENSORS carry 16-bit counters and an 8-bit step; they become 32-bit counters and a 32-bit seq
 * by adding the wrapped differences, exact while a wheel moves under 2^15 counts a period.
 * SESSION's CRC is checked under the session it announces (the codec's own is the protocol's
 * to change, through the link); it becomes OT_MSG_SESSION. FAULT_TRIGGER becomes
 * OT_MSG_FAULT_TRIGGER, its kind within the DBC's range. */
int ot_can_decode(ot_can_codec_t *c, const ot_can_frame_t *f, ot_msg_t *msg);

/* The largest compare value BRIDGES carries (14 bits): four times a 12-bit period. */
#define OT_CAN_COMPARE_MAX 16383

/* BRIDGES for a command: compare_i = round(|duty_i| * period), beyond the period when the bench
 * lifts the limit, saturated to OT_CAN_COMPARE_MAX, and direction_i = sign(duty_i). */
void ot_can_encode_bridges(const ot_can_codec_t *c, const ot_msg_bridges_t *cmd, uint32_t pwm_period,
                           ot_can_frame_t *out);

/* The most frames one step's telemetry takes. */
#define OT_CAN_TELEMETRY_FRAMES_MAX 5u

/* The telemetry of one step: TEL_DESIRED, TEL_ESTIMATE, TEL_U and TEL_CLOCK (the path clock's
 * lag) on every tel_every-th step, then TEL_STEP (U_H and status), each with the next value of
 * the telemetry's counter and sealed under the session. Returns the number of frames written to
 * out[0..OT_CAN_TELEMETRY_FRAMES_MAX - 1]. */
unsigned ot_can_encode_telemetry(ot_can_codec_t *c, const ot_msg_telemetry_t *t,
                                 ot_can_frame_t out[OT_CAN_TELEMETRY_FRAMES_MAX]);

/* FACTS_A, FACTS_B and FACTS_C (the plan it holds): what the firmware was built for (ot_facts.h), each with the next value of
 * the telemetry's counter and sealed under the session; the periods saturate to 16 bits. */
#define OT_CAN_FACTS_FRAMES 3u
unsigned ot_can_encode_facts(ot_can_codec_t *c, const ot_msg_facts_t *f,
                             ot_can_frame_t out[OT_CAN_FACTS_FRAMES]);

/* HEARTBEAT: state (0 idle, 1 configured, 2 running, 3 stopped), status and the refusals. */
void ot_can_encode_heartbeat(ot_can_codec_t *c, uint8_t state, uint32_t status, ot_can_frame_t *out);

/* FAULT_RECORD: what a fault handler recorded: the exception (OT_MCU_FAULT_*, 3..6), the CFSR and
 * HFSR's FORCED bit (nonzero: set). Returns 0 and writes nothing for a kind outside 3..6. */
int ot_can_encode_fault_record(ot_can_codec_t *c, uint32_t kind, uint32_t cfsr, uint32_t forced,
                               ot_can_frame_t *out);

#endif /* OT_CAN_CODEC_H */
