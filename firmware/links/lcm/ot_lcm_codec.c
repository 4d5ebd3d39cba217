/* ot_lcm_codec.c: the bench's LCM messages as the records of ot_msg.h and back (ot_lcm_codec.h).
 * The bench's messages carry SI doubles, and only this file converts them, by rounding to the
 * integer records of ot_msg.h; the protocol layer validates what it gets. */
#include "ot_lcm_codec.h"

#include <math.h>
#include <string.h>

#include "omnitrack_actuators_t.h"
#include "omnitrack_firmware_facts_t.h"
#include "omnitrack_path_t.h"
#include "omnitrack_plan_t.h"
#include "omnitrack_run_control_t.h"
#include "omnitrack_sensors_t.h"
#include "omnitrack_telemetry_t.h"
#include "ot_lcm_check.h"

/* One raw message: what lcm_recv_buf_t carries that the decoders read. */
typedef struct {
    const void *data;
    uint32_t data_size;
} raw_t;

static q11_20_t to_q20(double v)
{
    if (!isfinite(v)) {
        return 0;
    }
    const double s = v * (double)OT_Q20_ONE;
    if (s > 2147483647.0) {
        return INT32_MAX;
    }
    if (s < -2147483648.0) {
        return INT32_MIN;
    }
    return (q11_20_t)llround(s);
}

static q3_28_t to_q28_angle(double rad)
{
    if (!isfinite(rad)) {
        return 0;
    }
    const double w = remainder(rad, 2.0 * 3.14159265358979323846); /* [-pi, pi]: fits Q3.28 */
    return (q3_28_t)llround(w * 268435456.0);
}

static int64_t to_us(double s)
{
    return (isfinite(s) && (fabs(s) < 1e12)) ? (int64_t)llround(s * 1e6) : INT64_MIN / 2;
}

static double from_q20(q11_20_t v)
{
    return (double)v / (double)OT_Q20_ONE;
}
static double from_q28(q3_28_t v)
{
    return (double)v / 268435456.0;
}

/* FNV-1a of the scenario name: a repeat of one configuration must name the same scenario. */
static uint32_t tag_of(const char *s)
{
    uint32_t h = 2166136261u;
    for (; (s != NULL) && (*s != '\0'); s++) {
        h = (h ^ (uint8_t)*s) * 16777619u;
    }
    return h;
}

/* Every message's shape is checked (ot_lcm_check.h) before a generated decoder sees it:
 * lcm-gen's decoders trust the lengths inside a message (a count of 2^31-1 wraps their bounds
 * check, a negative string length reaches malloc), so a hostile packet could crash or steer the
 * firmware. The check also bounds a path's segments by what seg[] holds. */
static int shaped(ot_lcm_codec_t *c, int ok)
{
    if (!ok && (c->refused < UINT32_MAX)) {
        c->refused++;
    }
    return ok;
}

static void on_sensors(ot_lcm_codec_t *c, const raw_t *rbuf)
{
    omnitrack_sensors_t m;
    if (!shaped(c, ot_lcm_check_sensors_t(rbuf->data, rbuf->data_size))
        || (omnitrack_sensors_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0)) {
        return;
    }
    c->msg.session = (uint64_t)m.session;
    if (m.seq == OT_SENSORS_TICK_SEQ) {
        c->msg.kind = OT_MSG_TICK; /* the board's clock, without readings */
        c->msg.u.tick.utime_us = m.utime;
        c->have_msg = 1;
        return;
    }
    c->msg.kind = OT_MSG_SAMPLE;
    c->msg.u.sample.seq = m.seq;
    c->msg.u.sample.utime_us = m.utime;
    for (int i = 0; i < 3; i++) {
        c->msg.u.sample.encoder[i] = (uint32_t)m.encoder[i]; /* modular: two's-complement counters */
    }
    c->have_msg = 1;
}

static void on_run(ot_lcm_codec_t *c, const raw_t *rbuf)
{
    omnitrack_run_control_t m;
    if (!shaped(c, ot_lcm_check_run_control_t(rbuf->data, rbuf->data_size))
        || (omnitrack_run_control_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0)) {
        return;
    }
    c->msg.session = (uint64_t)m.session;
    if (!c->session_pinned) {
        c->session = (uint64_t)m.session;
    }
    if (m.command == OT_CMD_STOP) {
        c->msg.kind = OT_MSG_STOP;
        c->have_msg = 1;
    } else if (m.command == OT_CMD_RUN) {
        ot_msg_config_t *cfg = &c->msg.u.config;
        cfg->tag = tag_of(m.scenario);
        cfg->steps = m.steps;
        cfg->robust = m.robust;
        cfg->trajectory = m.trajectory;
        cfg->t0_us = to_us(m.t0);
        cfg->start_us = to_us(m.start_time);
        cfg->u_limit = to_q20(m.u_limit);
        cfg->x0.x = to_q20(m.x0[0]);
        cfg->x0.y = to_q20(m.x0[1]);
        cfg->x0.th = to_q28_angle(m.x0[2]);
        OT_RUN_OPTIONS_FROM_LCM(&cfg->options, &m, to_q20);
        c->msg.kind = OT_MSG_CONFIG;
        c->have_msg = 1;
    }
    omnitrack_run_control_t_decode_cleanup(&m);
}

static void on_path(ot_lcm_codec_t *c, const raw_t *rbuf)
{
    omnitrack_path_t m;
    if (!shaped(c, ot_lcm_check_path_t(rbuf->data, rbuf->data_size))
        || (omnitrack_path_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0)) {
        return;
    }
    /* An empty path is announced and ends void: the protocol refuses a path run without one. */
    c->path_n = m.n_segments;
    const int n = ((m.n_segments >= 1) && (m.n_segments <= (int)OT_PATH_MAX_SEGMENTS)) ? m.n_segments : 0;
    for (int k = 0; k < n; k++) {
        c->seg[k].index = k;
        c->seg[k].duration_us = m.duration_us[k];
        for (int j = 0; j < (int)OT_PATH_COEFFS; j++) {
            c->seg[k].coeff[0][j] = m.x_q20[k][j];
            c->seg[k].coeff[1][j] = m.y_q20[k][j];
            c->seg[k].coeff[2][j] = m.th_q20[k][j];
        }
    }
    c->path_session = (uint64_t)m.session;
    omnitrack_path_t_decode_cleanup(&m);
    c->path_next = -1;
}

/* The next record of a pending path upload, if any. */
static int next_path_record(ot_lcm_codec_t *c, ot_msg_t *msg)
{
    if (c->path_next == -2) {
        return 0;
    }
    const int32_t held = ((c->path_n >= 1) && (c->path_n <= (int32_t)OT_PATH_MAX_SEGMENTS)) ? c->path_n : 0;
    msg->session = c->path_session;
    if (c->path_next == -1) {
        msg->kind = OT_MSG_PATH_BEGIN;
        msg->u.path_begin.n_segments = c->path_n;
        c->path_next = 0;
    } else if (c->path_next < held) {
        msg->kind = OT_MSG_PATH_SEGMENT;
        msg->u.path_segment = c->seg[c->path_next];
        c->path_next++;
    } else {
        msg->kind = OT_MSG_PATH_END;
        msg->u.path_end.intact = 1u;
        c->path_next = -2;
    }
    return 1;
}

static void on_plan(ot_lcm_codec_t *c, const raw_t *rbuf)
{
    omnitrack_plan_t m;
    if (!shaped(c, ot_lcm_check_plan_t(rbuf->data, rbuf->data_size))
        || (omnitrack_plan_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0)) {
        return;
    }
    /* the shape check holds n_knots within 0..OT_PLAN_MAX_KNOTS; the protocol checks the rest */
    c->plan_n = m.n_knots;
    for (int k = 0; k < m.n_knots; k++) {
        c->plan_rate[k] = m.rate_q14[k];
    }
    c->plan_knot_us = m.knot_us;
    c->plan_crc = (uint32_t)m.crc32;
    c->plan_session = (uint64_t)m.session;
    omnitrack_plan_t_decode_cleanup(&m);
    c->plan_next = -1;
}

/* The next record of a pending plan upload, if any. */
static int next_plan_record(ot_lcm_codec_t *c, ot_msg_t *msg)
{
    if (c->plan_next == -2) {
        return 0;
    }
    msg->session = c->plan_session;
    if (c->plan_next == -1) {
        msg->kind = OT_MSG_PLAN_BEGIN;
        msg->u.plan_begin.n_knots = c->plan_n;
        msg->u.plan_begin.knot_us = c->plan_knot_us;
        c->plan_next = 0;
    } else if (c->plan_next < c->plan_n) {
        const int32_t left = c->plan_n - c->plan_next;
        const uint32_t count = (left > (int32_t)OT_PLAN_CHUNK_RATES) ? OT_PLAN_CHUNK_RATES : (uint32_t)left;
        msg->kind = OT_MSG_PLAN_CHUNK;
        msg->u.plan_chunk.index = c->plan_next;
        msg->u.plan_chunk.count = count;
        for (uint32_t k = 0; k < OT_PLAN_CHUNK_RATES; k++) {
            msg->u.plan_chunk.rate[k] = (k < count) ? c->plan_rate[c->plan_next + (int32_t)k] : 0;
        }
        c->plan_next += (int32_t)count;
    } else {
        msg->kind = OT_MSG_PLAN_END;
        msg->u.plan_end.intact = 1u;
        msg->u.plan_end.crc32 = c->plan_crc;
        c->plan_next = -2;
    }
    return 1;
}

void ot_lcm_codec_init(ot_lcm_codec_t *c)
{
    memset(c, 0, sizeof *c);
    c->path_next = -2;
    c->plan_next = -2;
}

void ot_lcm_codec_pin_session(ot_lcm_codec_t *c, uint64_t session)
{
    c->session = session;
    c->session_pinned = 1;
}

void ot_lcm_codec_put(ot_lcm_codec_t *c, ot_lcm_in_t in, const void *data, uint32_t size)
{
    const raw_t rbuf = { data, size };
    if (data == NULL) {
        (void)shaped(c, 0);
        return;
    }
    if (in == OT_LCM_SENSORS) {
        on_sensors(c, &rbuf);
    } else if (in == OT_LCM_RUN) {
        on_run(c, &rbuf);
    } else if (in == OT_LCM_PATH) {
        on_path(c, &rbuf);
    } else if (in == OT_LCM_PLAN) {
        on_plan(c, &rbuf);
    }
}

int ot_lcm_codec_take(ot_lcm_codec_t *c, ot_msg_t *msg)
{
    if (next_path_record(c, msg) || next_plan_record(c, msg)) {
        return 1;
    }
    if (c->have_msg) {
        c->have_msg = 0;
        *msg = c->msg;
        return 1;
    }
    return 0;
}

int ot_lcm_codec_actuators(const ot_lcm_codec_t *c, const ot_msg_bridges_t *cmd, uint8_t *buf, int max)
{
    omnitrack_actuators_t m;
    m.utime = cmd->utime_us;
    m.session = (int64_t)c->session;
    m.seq = cmd->seq;
    for (int i = 0; i < 3; i++) {
        m.duty_q20[i] = cmd->duty[i];
        m.pwm_compare[i] = (int32_t)cmd->bridges.compare[i];
        m.direction[i] = cmd->bridges.direction[i];
    }
    m.status = (int32_t)cmd->status;
    return omnitrack_actuators_t_encode(buf, 0, max, &m);
}

int ot_lcm_codec_telemetry(const ot_lcm_codec_t *c, const ot_msg_telemetry_t *t, uint8_t *buf, int max)
{
    omnitrack_telemetry_t m;
    m.utime = t->utime_us;
    m.session = (int64_t)c->session;
    m.seq = t->seq;
    m.x_d[0] = from_q20(t->d.pose.x);
    m.x_d[1] = from_q20(t->d.pose.y);
    m.x_d[2] = from_q28(t->d.pose.th);
    m.x_est[0] = from_q20(t->x.x);
    m.x_est[1] = from_q20(t->x.y);
    m.x_est[2] = from_q28(t->x.th);
    for (int i = 0; i < 3; i++) {
        m.v_d[i] = from_q20(t->d.vel[i]);
        m.a_d[i] = from_q20(t->d.acc[i]);
        m.v_est[i] = from_q20(t->v[i]);
        m.e[i] = from_q20(t->e[i]);
        m.u[i] = from_q20(t->u[i]);
        m.u_h[i] = from_q20(t->u_h[i]);
        m.duty[i] = from_q20(t->duty[i]);
    }
    m.status = (int32_t)t->status;
    m.time_lag = (double)t->path_lag_us * 1e-6;
    return omnitrack_telemetry_t_encode(buf, 0, max, &m);
}

int ot_lcm_codec_facts(const ot_lcm_codec_t *c, const ot_msg_facts_t *f, int64_t utime_us, uint8_t *buf,
                       int max)
{
    omnitrack_firmware_facts_t m;
    m.utime = utime_us;
    m.session = (int64_t)c->session;
    m.board = (char *)(uintptr_t)f->board; /* lcm-gen's struct is not const-correct; encode only reads */
    m.board_id = (int32_t)f->board_id;
    m.pwm_period_counts = (int32_t)f->pwm_period_counts;
    m.control_period_us = (int32_t)f->control_period_us;
    m.robot_sha256 = (char *)(uintptr_t)f->robot_sha256;
    m.plan_knots = f->plan_refused ? -1 : (int32_t)f->plan_knots;
    m.plan_crc32 = (int64_t)f->plan_crc32;
    return omnitrack_firmware_facts_t_encode(buf, 0, max, &m);
}
