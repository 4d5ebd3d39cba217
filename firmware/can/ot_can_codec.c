/* ot_can_codec.c: frames to records and back; all bit packing is the generated ot_can code. */
#include "ot_can_codec.h"

#include <string.h>

#include "ot_can.h"
#include "ot_can_e2e.h"

enum { CFG_A = 1, CFG_B = 2, CFG_C = 4, CFG_D = 8, CFG_ALL = 15 };

void ot_can_codec_init(ot_can_codec_t *c, uint8_t node, uint16_t tel_every, uint32_t period_us)
{
    memset(c, 0, sizeof *c);
    c->period_us = period_us;
    c->node = (node <= OT_CAN_NODE_MAX) ? node : 0u;
    c->tel_every = tel_every;
}

static int refuse(ot_can_codec_t *c, ot_can_refusal_t why)
{
    if (c->refused < UINT32_MAX) {
        c->refused++;
    }
    if (c->refused_by[why] < UINT32_MAX) {
        c->refused_by[why]++;
    }
    c->last_refusal = (uint8_t)why;
    return 0;
}

void ot_can_codec_refuse(ot_can_codec_t *c, ot_can_refusal_t why)
{
    if ((why > OT_CAN_REFUSED_NONE) && (why < OT_CAN_REFUSED_REASONS)) {
        (void)refuse(c, why);
    }
}

/* The frames a controller receives (the DBC's BENCH -> CONTROLLER messages), with their lengths:
 * the decoder's list and the hardware filters' (ot_can_codec_receive_ids). */
static const struct {
    uint8_t cmd;
    uint8_t len;
} RECEIVED[] = {
    { OT_CAN_STOP_FRAME_ID, OT_CAN_STOP_LENGTH },
    { OT_CAN_ARM_FRAME_ID, OT_CAN_ARM_LENGTH },
    { OT_CAN_SENSORS_FRAME_ID, OT_CAN_SENSORS_LENGTH },
    { OT_CAN_BENCH_ALIVE_FRAME_ID, OT_CAN_BENCH_ALIVE_LENGTH },
    { OT_CAN_TICK_FRAME_ID, OT_CAN_TICK_LENGTH },
    { OT_CAN_CONFIG_A_FRAME_ID, OT_CAN_CONFIG_A_LENGTH },
    { OT_CAN_CONFIG_B_FRAME_ID, OT_CAN_CONFIG_B_LENGTH },
    { OT_CAN_CONFIG_C_FRAME_ID, OT_CAN_CONFIG_C_LENGTH },
    { OT_CAN_CONFIG_D_FRAME_ID, OT_CAN_CONFIG_D_LENGTH },
    { OT_CAN_PATH_BEGIN_FRAME_ID, OT_CAN_PATH_BEGIN_LENGTH },
    { OT_CAN_PATH_DATA_FRAME_ID, OT_CAN_PATH_DATA_LENGTH },
    { OT_CAN_PATH_END_FRAME_ID, OT_CAN_PATH_END_LENGTH },
    { OT_CAN_SESSION_FRAME_ID, OT_CAN_SESSION_LENGTH },
    { OT_CAN_FAULT_TRIGGER_FRAME_ID, OT_CAN_FAULT_TRIGGER_LENGTH },
    { OT_CAN_PLAN_BEGIN_FRAME_ID, OT_CAN_PLAN_BEGIN_LENGTH },
    { OT_CAN_PLAN_DATA_FRAME_ID, OT_CAN_PLAN_DATA_LENGTH },
    { OT_CAN_PLAN_END_FRAME_ID, OT_CAN_PLAN_END_LENGTH },
};
#define N_RECEIVED (sizeof RECEIVED / sizeof RECEIVED[0])
_Static_assert(N_RECEIVED <= OT_CAN_RECEIVE_IDS_MAX, "OT_CAN_RECEIVE_IDS_MAX holds every received frame");

static unsigned expected_length(uint16_t cmd)
{
    for (unsigned k = 0; k < N_RECEIVED; k++) {
        if (RECEIVED[k].cmd == cmd) {
            return RECEIVED[k].len;
        }
    }
    return 0u; /* not a frame this node receives */
}

unsigned ot_can_codec_receive_ids(const ot_can_codec_t *c, uint16_t *ids, unsigned cap)
{
    unsigned n = 0;
    for (unsigned k = 0; (k < N_RECEIVED) && (n < cap); k++) {
        ids[n++] = ot_can_id(c->node, RECEIVED[k].cmd);
    }
    return n;
}

/* The alive counter of the frames that carry one besides SENSORS, whose step is the counter. */
static uint8_t counter_of(uint16_t cmd, const uint8_t *d)
{
    switch (cmd) {
    case OT_CAN_STOP_FRAME_ID:
    case OT_CAN_BENCH_ALIVE_FRAME_ID:
        return (uint8_t)(d[0] & 0x0Fu);
    case OT_CAN_FAULT_TRIGGER_FRAME_ID:
        return (uint8_t)(d[1] & 0x0Fu);
    case OT_CAN_SESSION_FRAME_ID:
        return (uint8_t)(d[4] & 0x0Fu);
    case OT_CAN_ARM_FRAME_ID:
    case OT_CAN_PATH_END_FRAME_ID:
    case OT_CAN_TICK_FRAME_ID:
        return (uint8_t)(d[2] & 0x0Fu);
    default:
        return (uint8_t)(d[6] & 0x0Fu);
    }
}

static int counter_accepted(ot_can_codec_t *c, uint16_t cmd, uint8_t counter)
{
    const uint32_t bit = 1u << cmd;
    if (((c->have_counter & bit) != 0u) && !ot_can_counter_fresh(c->last_counter[cmd], counter)) {
        return 0;
    }
    c->have_counter |= bit;
    c->last_counter[cmd] = counter;
    return 1;
}

static int on_sensors(ot_can_codec_t *c, const ot_can_frame_t *f, ot_msg_t *msg)
{
    struct ot_can_sensors_t s;
    (void)ot_can_sensors_unpack(&s, f->data, f->len);
    const uint16_t enc[3] = { s.encoder0, s.encoder1, s.encoder2 };
    if (!c->have_sample) {
        /* The counters start near zero: sign-extending the first reading gives the 32-bit value. */
        c->seq = (int32_t)s.step;
        for (unsigned i = 0; i < 3u; i++) {
            c->enc[i] = (uint32_t)(int32_t)(int16_t)enc[i];
        }
        c->have_sample = 1;
    } else {
        const int8_t step_delta = (int8_t)(uint8_t)(s.step - c->last_step);
        if (step_delta <= 0) {
            /* a repeat (the stored reply) or an older sample (ignored): the counters stay */
            msg->kind = OT_MSG_SAMPLE;
            msg->u.sample.seq = (int32_t)((int64_t)c->seq + step_delta);
            msg->u.sample.utime_us = (int64_t)msg->u.sample.seq * c->period_us;
            memcpy(msg->u.sample.encoder, c->enc, sizeof c->enc);
            return 1;
        }
        c->seq = ((int64_t)c->seq + step_delta > INT32_MAX) ? INT32_MAX : c->seq + step_delta;
        for (unsigned i = 0; i < 3u; i++) {
            c->enc[i] += (uint32_t)(int32_t)(int16_t)(uint16_t)(enc[i] - c->last_enc[i]);
        }
    }
    c->last_step = s.step;
    memcpy(c->last_enc, enc, sizeof enc);
    msg->kind = OT_MSG_SAMPLE;
    msg->u.sample.seq = c->seq;
    /* The lock-step time base is the step: t_k = k * period, as the plant's clock. */
    msg->u.sample.utime_us = (int64_t)c->seq * c->period_us;
    memcpy(msg->u.sample.encoder, c->enc, sizeof c->enc);
    return 1;
}

/* A clock tick in place of a sample: its 16-bit step, extended around the last sample's, moves
 * the step count on (so a long run of lost samples does not confuse the 8-bit step of the next
 * one) and gives the board's time; the counters are not touched. */
static int on_tick(ot_can_codec_t *c, const ot_can_frame_t *f, ot_msg_t *msg)
{
    struct ot_can_tick_t t;
    (void)ot_can_tick_unpack(&t, f->data, f->len);
    const int16_t delta = (int16_t)(uint16_t)(t.step - (uint16_t)c->seq);
    const int64_t seq = (int64_t)c->seq + delta;
    if ((seq < 0) || (seq > INT32_MAX)) {
        return refuse(c, OT_CAN_REFUSED_RANGE);
    }
    if (c->have_sample && (delta > 0)) {
        c->seq = (int32_t)seq;
        c->last_step = (uint8_t)seq;
    }
    msg->kind = OT_MSG_TICK;
    msg->u.tick.utime_us = seq * (int64_t)c->period_us;
    return 1;
}

static int on_arm(ot_can_codec_t *c, const ot_can_frame_t *f, ot_msg_t *msg)
{
    struct ot_can_arm_t a;
    (void)ot_can_arm_unpack(&a, f->data, f->len);
    if ((c->cfg_have != CFG_ALL) || (a.tag != c->cfg_tag)) {
        return refuse(c, OT_CAN_REFUSED_RANGE); /* armed before its configuration was whole */
    }
    if (!c->armed || (a.tag != c->armed_tag)) {
        c->have_sample = 0; /* a new run: its counters start again */
    }
    c->armed = 1;
    c->armed_tag = a.tag;
    c->cfg_have = 0; /* each ARM needs its own four CONFIG frames */
    c->cfg.tag = a.tag;
    msg->kind = OT_MSG_CONFIG;
    msg->u.config = c->cfg;
    return 1;
}

static int on_config(ot_can_codec_t *c, uint16_t cmd, const ot_can_frame_t *f)
{
    switch (cmd) {
    case OT_CAN_CONFIG_A_FRAME_ID: {
        struct ot_can_config_a_t m;
        (void)ot_can_config_a_unpack(&m, f->data, f->len);
        c->cfg.trajectory = m.trajectory;
        c->cfg.robust = m.robust;
        OT_RUN_OPTIONS_FROM_CONFIG_A(&c->cfg.options, &m);
        c->cfg.u_limit = m.u_limit;
        c->cfg_have |= CFG_A;
        break;
    }
    case OT_CAN_CONFIG_B_FRAME_ID: {
        struct ot_can_config_b_t m;
        (void)ot_can_config_b_unpack(&m, f->data, f->len);
        c->cfg.t0_us = (int64_t)m.t0;
        c->cfg.start_us = (int64_t)m.start * 1000;
        OT_RUN_OPTIONS_FROM_CONFIG_B(&c->cfg.options, &m);
        c->cfg_have |= CFG_B;
        break;
    }
    case OT_CAN_CONFIG_C_FRAME_ID: {
        struct ot_can_config_c_t m;
        (void)ot_can_config_c_unpack(&m, f->data, f->len);
        c->cfg.x0.x = m.x0_x;
        c->cfg.x0.y = m.x0_y;
        OT_RUN_OPTIONS_FROM_CONFIG_C(&c->cfg.options, &m);
        c->cfg_have |= CFG_C;
        break;
    }
    default: {
        struct ot_can_config_d_t m;
        (void)ot_can_config_d_unpack(&m, f->data, f->len);
        c->cfg.x0.th = m.x0_th;
        c->cfg_tag = m.tag;
        OT_RUN_OPTIONS_FROM_CONFIG_D(&c->cfg.options, &m);
        c->cfg.steps = 0;
        c->cfg_have |= CFG_D;
        break;
    }
    }
    return 0;
}

static int path_end_message(ot_can_codec_t *c, ot_msg_t *msg, uint8_t intact)
{
    c->path_open = 0;
    msg->kind = OT_MSG_PATH_END;
    msg->u.path_end.intact = intact;
    return 1;
}

static int on_path(ot_can_codec_t *c, uint16_t cmd, const ot_can_frame_t *f, ot_msg_t *msg)
{
    if (cmd == OT_CAN_PATH_BEGIN_FRAME_ID) {
        struct ot_can_path_begin_t m;
        (void)ot_can_path_begin_unpack(&m, f->data, f->len);
        c->path_open = 1;
        c->path_broken = 0;
        c->path_n = m.n_segments;
        c->path_crc_expect = m.path_crc;
        c->path_crc = OT_CAN_CRC32_INIT;
        c->next_chunk = 0;
        msg->kind = OT_MSG_PATH_BEGIN;
        msg->u.path_begin.n_segments = m.n_segments;
        return 1;
    }
    if (!c->path_open) {
        return refuse(c, OT_CAN_REFUSED_RANGE);
    }
    if (cmd == OT_CAN_PATH_END_FRAME_ID) {
        struct ot_can_path_end_t m;
        (void)ot_can_path_end_unpack(&m, f->data, f->len);
        const int32_t words = c->path_n * (int32_t)OT_CAN_WORDS_PER_SEGMENT;
        const uint8_t intact = (!c->path_broken) && (m.n_chunks == (uint32_t)c->next_chunk)
                               && (c->next_chunk == words)
                               && (OT_CAN_CRC32_FINAL(c->path_crc) == c->path_crc_expect);
        return path_end_message(c, msg, intact);
    }
    struct ot_can_path_data_t m;
    (void)ot_can_path_data_unpack(&m, f->data, f->len);
    if (c->path_broken) {
        return 0;
    }
    if ((int32_t)m.chunk != c->next_chunk
        || (c->next_chunk >= c->path_n * (int32_t)OT_CAN_WORDS_PER_SEGMENT)) {
        c->path_broken = 1; /* a lost or repeated chunk: nothing of this upload is used */
        return refuse(c, OT_CAN_REFUSED_RANGE);
    }
    c->path_crc = ot_can_crc32_word(c->path_crc, (uint32_t)m.word);
    const unsigned w = (unsigned)c->next_chunk % OT_CAN_WORDS_PER_SEGMENT;
    if (w == 0u) {
        c->seg.index = c->next_chunk / (int32_t)OT_CAN_WORDS_PER_SEGMENT;
        c->seg.duration_us = (int64_t)(uint32_t)m.word;
    } else {
        const unsigned k = (w - 1u) / OT_PATH_COEFFS;
        const unsigned j = (w - 1u) % OT_PATH_COEFFS;
        c->seg.coeff[k][j] = m.word;
    }
    c->next_chunk++;
    if (w + 1u == OT_CAN_WORDS_PER_SEGMENT) {
        msg->kind = OT_MSG_PATH_SEGMENT;
        msg->u.path_segment = c->seg;
        return 1;
    }
    return 0;
}

/* A timing plan: PLAN_BEGIN, PLAN_DATA two knots at a time in order, PLAN_END with the rates'
 * CRC-32, which the protocol checks; a lost or repeated frame voids the upload. */
static int on_plan(ot_can_codec_t *c, uint16_t cmd, const ot_can_frame_t *f, ot_msg_t *msg)
{
    if (cmd == OT_CAN_PLAN_BEGIN_FRAME_ID) {
        struct ot_can_plan_begin_t m;
        (void)ot_can_plan_begin_unpack(&m, f->data, f->len);
        c->plan_open = 1;
        c->plan_broken = 0;
        c->plan_n = (int32_t)m.n_knots;
        c->plan_next = 0;
        msg->kind = OT_MSG_PLAN_BEGIN;
        msg->u.plan_begin.n_knots = (int32_t)m.n_knots;
        msg->u.plan_begin.knot_us = (int64_t)m.knot_us;
        return 1;
    }
    if (!c->plan_open) {
        return refuse(c, OT_CAN_REFUSED_RANGE);
    }
    if (cmd == OT_CAN_PLAN_END_FRAME_ID) {
        struct ot_can_plan_end_t m;
        (void)ot_can_plan_end_unpack(&m, f->data, f->len);
        c->plan_open = 0;
        msg->kind = OT_MSG_PLAN_END;
        msg->u.plan_end.intact = ((!c->plan_broken) && (c->plan_next == c->plan_n)) ? 1u : 0u;
        msg->u.plan_end.crc32 = m.plan_crc;
        return 1;
    }
    struct ot_can_plan_data_t m;
    (void)ot_can_plan_data_unpack(&m, f->data, f->len);
    if (c->plan_broken) {
        return 0;
    }
    if (((int32_t)m.index != c->plan_next) || (c->plan_next >= c->plan_n)) {
        c->plan_broken = 1;
        return refuse(c, OT_CAN_REFUSED_RANGE);
    }
    const int32_t left = c->plan_n - c->plan_next;
    msg->kind = OT_MSG_PLAN_CHUNK;
    msg->u.plan_chunk.index = c->plan_next;
    msg->u.plan_chunk.count = (left >= 2) ? 2u : 1u;
    for (unsigned k = 0; k < OT_PLAN_CHUNK_RATES; k++) {
        msg->u.plan_chunk.rate[k] = 0;
    }
    msg->u.plan_chunk.rate[0] = (int32_t)m.rate0;
    msg->u.plan_chunk.rate[1] = (int32_t)m.rate1;
    c->plan_next += (int32_t)msg->u.plan_chunk.count;
    return 1;
}

/* The session a SESSION frame announces; its CRC is sealed under that session. */
static uint32_t announced_session(const ot_can_frame_t *f)
{
    struct ot_can_session_t s;
    (void)ot_can_session_unpack(&s, f->data, f->len);
    return s.session;
}

static int on_fault_trigger(ot_can_codec_t *c, const ot_can_frame_t *f, ot_msg_t *msg)
{
    struct ot_can_fault_trigger_t t;
    (void)ot_can_fault_trigger_unpack(&t, f->data, f->len);
    if (!ot_can_fault_trigger_kind_is_in_range(t.kind)) {
        return refuse(c, OT_CAN_REFUSED_RANGE);
    }
    msg->kind = OT_MSG_FAULT_TRIGGER;
    msg->u.fault_trigger.kind = t.kind;
    return 1;
}

int ot_can_decode(ot_can_codec_t *c, const ot_can_frame_t *f, ot_msg_t *msg)
{
    if ((f->id > OT_CAN_ID_MAX) || (ot_can_node_of(f->id) != c->node)) {
        return 0; /* another node's frame: not ours to judge */
    }
    msg->session = c->session; /* every frame that passes has passed the session's CRC */
    const uint16_t cmd = ot_can_cmd_of(f->id);
    const unsigned len = expected_length(cmd);
    if (len == 0u) {
        return refuse(c, OT_CAN_REFUSED_ID);
    }
    if (f->len != len) {
        return refuse(c, OT_CAN_REFUSED_LENGTH);
    }
    /* SESSION is sealed under the session it announces; every other frame under the run's. */
    const uint32_t sealed_under = (cmd == OT_CAN_SESSION_FRAME_ID) ? announced_session(f) : c->session;
    if (!ot_can_e2e_intact_session(f, sealed_under)) {
        return refuse(c, OT_CAN_REFUSED_CRC); /* corrupted, or from another run */
    }
    if (cmd == OT_CAN_SENSORS_FRAME_ID) {
        return on_sensors(c, f, msg); /* its step is its counter: the protocol judges repeats */
    }
    if (!counter_accepted(c, cmd, counter_of(cmd, f->data))) {
        return refuse(c, OT_CAN_REFUSED_COUNTER);
    }
    switch (cmd) {
    case OT_CAN_STOP_FRAME_ID:
        msg->kind = OT_MSG_STOP;
        return 1;
    case OT_CAN_BENCH_ALIVE_FRAME_ID:
        msg->kind = OT_MSG_HEARTBEAT; /* the watchdog's contact on a timer-driven board */
        return 1;
    case OT_CAN_TICK_FRAME_ID:
        return on_tick(c, f, msg);
    case OT_CAN_SESSION_FRAME_ID:
        msg->kind = OT_MSG_SESSION;
        msg->session = sealed_under; /* the session it speaks for, not (yet) the run's */
        msg->u.session.session = sealed_under;
        return 1;
    case OT_CAN_FAULT_TRIGGER_FRAME_ID:
        return on_fault_trigger(c, f, msg);
    case OT_CAN_ARM_FRAME_ID:
        return on_arm(c, f, msg);
    case OT_CAN_PATH_BEGIN_FRAME_ID:
    case OT_CAN_PATH_DATA_FRAME_ID:
    case OT_CAN_PATH_END_FRAME_ID:
        return on_path(c, cmd, f, msg);
    case OT_CAN_PLAN_BEGIN_FRAME_ID:
    case OT_CAN_PLAN_DATA_FRAME_ID:
    case OT_CAN_PLAN_END_FRAME_ID:
        return on_plan(c, cmd, f, msg);
    default:
        return on_config(c, cmd, f);
    }
}

static int16_t sat_i16(int64_t v)
{
    return (int16_t)((v > INT16_MAX) ? INT16_MAX : ((v < INT16_MIN) ? INT16_MIN : v));
}

/* Rounded right shift by s, saturated to a signed field of `bits` bits. */
static int32_t shift_sat(int32_t v, unsigned s, unsigned bits)
{
    const int64_t hi = ((int64_t)1 << (bits - 1u)) - 1;
    const int64_t r = ((int64_t)v + ((int64_t)1 << (s - 1u))) >> s;
    return (int32_t)((r > hi) ? hi : ((r < -hi - 1) ? (-hi - 1) : r));
}

/* Q11.20 to Q4.11 (and Q3.28 to Q3.12): rounded, saturated to the 16-bit field. */
static int16_t q20_to_q11(int32_t v)
{
    return sat_i16(((int64_t)v + (1 << 8)) >> 9);
}

static int16_t q28_to_q12(int32_t v)
{
    return sat_i16(((int64_t)v + (1 << 15)) >> 16);
}

static void frame(ot_can_frame_t *f, uint8_t node, uint16_t cmd, unsigned len)
{
    memset(f, 0, sizeof *f);
    f->id = ot_can_id(node, cmd);
    f->len = (uint8_t)len;
}

void ot_can_encode_bridges(const ot_can_codec_t *c, const ot_msg_bridges_t *cmd, uint32_t pwm_period,
                           ot_can_frame_t *out)
{
    uint16_t cmp[3];
    int8_t dir[3];
    for (unsigned i = 0; i < 3u; i++) {
        const int64_t d = cmd->duty[i];
        const int64_t mag = (d < 0) ? -d : d;
        /* A bridge that is off sends its own compare: 0 coasts, > 0 brakes (ot_board.h). */
        const int64_t counts =
            (d == 0) ? (int64_t)cmd->bridges.compare[i] : ((mag * (int64_t)pwm_period + (1 << 19)) >> 20);
        cmp[i] = (uint16_t)((counts > OT_CAN_COMPARE_MAX) ? OT_CAN_COMPARE_MAX : counts);
        dir[i] = (int8_t)((d > 0) ? 1 : ((d < 0) ? -1 : 0));
    }
    struct ot_can_bridges_t m = { .compare0 = cmp[0],
                                  .direction0 = dir[0],
                                  .compare1 = cmp[1],
                                  .direction1 = dir[1],
                                  .compare2 = cmp[2],
                                  .direction2 = dir[2],
                                  .step = (uint8_t)cmd->seq,
                                  .crc = 0u };
    frame(out, c->node, OT_CAN_BRIDGES_FRAME_ID, OT_CAN_BRIDGES_LENGTH);
    (void)ot_can_bridges_pack(out->data, &m, sizeof out->data);
    ot_can_e2e_seal_session(out, c->session);
}

/* Each telemetry frame takes the next value of the telemetry's alive counter, and is sealed
 * under the run's session, as the bench's frames are: a frame of no session fails the check. */
static uint8_t tel_counter(ot_can_codec_t *c)
{
    const uint8_t now = c->tel_counter;
    c->tel_counter = (uint8_t)((now + 1u) & 0x0Fu);
    return now;
}

static void pose_frame(ot_can_codec_t *c, ot_can_frame_t *f, uint16_t cmd, const ot_pose_q_t *p)
{
    frame(f, c->node, cmd, OT_CAN_TEL_DESIRED_LENGTH);
    struct ot_can_tel_desired_t m = { .x = shift_sat(p->x, 6u, 18u), /* Q11.20 to Q3.14 */
                                      .y = shift_sat(p->y, 6u, 18u),
                                      .th = q28_to_q12(p->th),
                                      .counter = tel_counter(c),
                                      .crc = 0u };
    (void)ot_can_tel_desired_pack(f->data, &m, sizeof f->data);
    ot_can_e2e_seal_session(f, c->session);
}

unsigned ot_can_encode_telemetry(ot_can_codec_t *c, const ot_msg_telemetry_t *t,
                                 ot_can_frame_t out[OT_CAN_TELEMETRY_FRAMES_MAX])
{
    unsigned n = 0;
    if ((c->tel_every != 0u) && (t->seq >= 0) && ((t->seq % (int32_t)c->tel_every) == 0)) {
        pose_frame(c, &out[n++], OT_CAN_TEL_DESIRED_FRAME_ID, &t->d.pose);
        pose_frame(c, &out[n++], OT_CAN_TEL_ESTIMATE_FRAME_ID, &t->x);
        frame(&out[n], c->node, OT_CAN_TEL_U_FRAME_ID, OT_CAN_TEL_U_LENGTH);
        struct ot_can_tel_u_t u = { .u0 = q20_to_q11(t->u[0]),
                                    .u1 = q20_to_q11(t->u[1]),
                                    .u2 = q20_to_q11(t->u[2]),
                                    .counter = tel_counter(c),
                                    .crc = 0u };
        (void)ot_can_tel_u_pack(out[n].data, &u, sizeof out[0].data);
        ot_can_e2e_seal_session(&out[n++], c->session);
        frame(&out[n], c->node, OT_CAN_TEL_CLOCK_FRAME_ID, OT_CAN_TEL_CLOCK_LENGTH);
        const int64_t lag = t->path_lag_us;
        struct ot_can_tel_clock_t k = {
            .lag = (lag <= 0) ? 0u : ((lag >= (int64_t)UINT32_MAX) ? UINT32_MAX : (uint32_t)lag),
            .counter = tel_counter(c),
            .crc = 0u
        };
        (void)ot_can_tel_clock_pack(out[n].data, &k, sizeof out[0].data);
        ot_can_e2e_seal_session(&out[n++], c->session);
    }
    frame(&out[n], c->node, OT_CAN_TEL_STEP_FRAME_ID, OT_CAN_TEL_STEP_LENGTH);
    struct ot_can_tel_step_t s = { .u_h0 = (int16_t)shift_sat(t->u_h[0], 10u, 12u), /* Q11.20 to Q1.10 */
                                   .u_h1 = (int16_t)shift_sat(t->u_h[1], 10u, 12u),
                                   .u_h2 = (int16_t)shift_sat(t->u_h[2], 10u, 12u),
                                   .status = (uint16_t)t->status,
                                   .counter = tel_counter(c),
                                   .crc = 0u };
    (void)ot_can_tel_step_pack(out[n].data, &s, sizeof out[0].data);
    ot_can_e2e_seal_session(&out[n++], c->session);
    return n;
}

unsigned ot_can_encode_facts(ot_can_codec_t *c, const ot_msg_facts_t *f,
                             ot_can_frame_t out[OT_CAN_FACTS_FRAMES])
{
    frame(&out[0], c->node, OT_CAN_FACTS_A_FRAME_ID, OT_CAN_FACTS_A_LENGTH);
    struct ot_can_facts_a_t a = {
        .board_id = f->board_id,
        .pwm_period = (uint16_t)((f->pwm_period_counts > 0xFFFFu) ? 0xFFFFu : f->pwm_period_counts),
        .counter = tel_counter(c),
        .crc = 0u
    };
    (void)ot_can_facts_a_pack(out[0].data, &a, sizeof out[0].data);
    ot_can_e2e_seal_session(&out[0], c->session);
    frame(&out[1], c->node, OT_CAN_FACTS_B_FRAME_ID, OT_CAN_FACTS_B_LENGTH);
    struct ot_can_facts_b_t b = {
        .control_period = (uint16_t)((f->control_period_us > 0xFFFFu) ? 0xFFFFu : f->control_period_us),
        .robot_sha32 = f->robot_sha32,
        .counter = tel_counter(c),
        .crc = 0u
    };
    (void)ot_can_facts_b_pack(out[1].data, &b, sizeof out[1].data);
    ot_can_e2e_seal_session(&out[1], c->session);
    frame(&out[2], c->node, OT_CAN_FACTS_C_FRAME_ID, OT_CAN_FACTS_C_LENGTH);
    struct ot_can_facts_c_t p = { .plan_knots = (uint16_t)(f->plan_refused ? 0xFFFFu : f->plan_knots),
                                  .plan_crc = f->plan_crc32,
                                  .counter = tel_counter(c),
                                  .crc = 0u };
    (void)ot_can_facts_c_pack(out[2].data, &p, sizeof out[2].data);
    ot_can_e2e_seal_session(&out[2], c->session);
    return OT_CAN_FACTS_FRAMES;
}

void ot_can_encode_heartbeat(ot_can_codec_t *c, uint8_t state, uint32_t status, ot_can_frame_t *out)
{
    frame(out, c->node, OT_CAN_HEARTBEAT_FRAME_ID, OT_CAN_HEARTBEAT_LENGTH);
    struct ot_can_heartbeat_t m = { .state = state,
                                    .status = (uint16_t)status,
                                    .refused = (uint16_t)((c->refused > 0xFFFFu) ? 0xFFFFu : c->refused),
                                    .last_refusal = c->last_refusal,
                                    .counter = c->tx_counter,
                                    .crc = 0u };
    c->tx_counter = (uint8_t)((c->tx_counter + 1u) & 0x0Fu);
    (void)ot_can_heartbeat_pack(out->data, &m, sizeof out->data);
    ot_can_e2e_seal_session(out, c->session);
}

int ot_can_encode_fault_record(ot_can_codec_t *c, uint32_t kind, uint32_t cfsr, uint32_t forced,
                               ot_can_frame_t *out)
{
    if ((kind > 0xFFu) || !ot_can_fault_record_kind_is_in_range((uint8_t)kind)) {
        return 0;
    }
    frame(out, c->node, OT_CAN_FAULT_RECORD_FRAME_ID, OT_CAN_FAULT_RECORD_LENGTH);
    struct ot_can_fault_record_t m = { .kind = (uint8_t)kind,
                                       .cfsr = cfsr,
                                       .forced = (forced != 0u) ? 1u : 0u,
                                       .counter = c->tx_fault_counter,
                                       .crc = 0u };
    c->tx_fault_counter = (uint8_t)((c->tx_fault_counter + 1u) & 0x0Fu);
    (void)ot_can_fault_record_pack(out->data, &m, sizeof out->data);
    ot_can_e2e_seal_session(out, c->session);
    return 1;
}
