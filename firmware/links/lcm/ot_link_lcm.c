/* ot_link_lcm.c: ot_link.h over LCM for the bench. Samples and commands arrive as sensors_t,
 * run_control_t and path_t; the replies leave as actuators_t and telemetry_t. This is a host
 * process: the bench's messages carry SI doubles, and only this file converts them, by rounding
 * to the integer records of ot_msg.h; the protocol layer validates what it gets. */
#define _POSIX_C_SOURCE 200809L
#include "ot_link_lcm.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include <lcm/lcm.h>

#include "omnitrack_actuators_t.h"
#include "omnitrack_path_t.h"
#include "omnitrack_run_control_t.h"
#include "omnitrack_sensors_t.h"
#include "omnitrack_telemetry_t.h"
#include "ot_link.h"
#include "ot_protocol.h"
#include "ot_verify.h"

#define CHANNEL_MAX 160
#define TX_MAX      1024

static struct {
    lcm_t *lcm;
    char ch_sensors[CHANNEL_MAX], ch_actuators[CHANNEL_MAX], ch_telemetry[CHANNEL_MAX];
    char ch_run[CHANNEL_MAX], ch_path[CHANNEL_MAX];
    ot_msg_t msg; /* the message the last lcm_handle produced */
    int have_msg;
    int failed;
    uint32_t refused; /* messages refused before decoding: wrong size or length fields */
    /* A path_t becomes PATH_BEGIN, one PATH_SEGMENT each, PATH_END, handed out in turn. */
    ot_msg_path_segment_t seg[OT_PATH_MAX_SEGMENTS];
    int32_t path_n;    /* segments held in seg[] */
    int32_t path_next; /* -1: begin is due; path_n: end is due; -2: nothing pending */
    uint64_t path_session;
    uint64_t session;   /* stamped on every message sent */
    int session_pinned; /* else the session of the last run_control_t is stamped */
    uint8_t tx[TX_MAX]; /* encode buffer: no allocation per step */
} g = { .path_next = -2 };

static const char *g_url;

void ot_link_lcm_set_session(uint64_t session)
{
    g.session = session;
    g.session_pinned = 1;
}
static const char *g_prefix;

void ot_link_lcm_configure(const char *lcm_url, const char *prefix)
{
    g_url = lcm_url;
    g_prefix = prefix;
}

const char *ot_link_name(void)
{
    return "lcm";
}

static int channel(char *dst, const char *suffix)
{
    const int n = snprintf(dst, CHANNEL_MAX, "%s%s", g_prefix, suffix);
    return (n > 0) && (n < CHANNEL_MAX);
}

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

/* Every message is sized before a generated decoder sees it: lcm-gen's decoders trust the
 * lengths inside a message (a count of 2^31-1 wraps their bounds check, a negative string
 * length reaches malloc), so a hostile packet could crash or steer the firmware. */
#define FINGERPRINT_BYTES  8u
#define SENSORS_BYTES      (FINGERPRINT_BYTES + 8u + 8u + 4u + 12u)
#define PATH_HEAD_BYTES    (FINGERPRINT_BYTES + 8u + 8u + 4u)
#define PATH_SEGMENT_BYTES (4u + 3u * 6u * 4u)
#define RUN_FIXED_BYTES    (FINGERPRINT_BYTES + 8u + 8u + 1u + 4u + 1u + 1u + 8u + 8u + 8u + 24u + 4u)
#define SCENARIO_MAX       256

static int32_t be_i32(const uint8_t *p)
{
    return (int32_t)(((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8)
                     | (uint32_t)p[3]);
}

static uint64_t be_u64(const uint8_t *p)
{
    return ((uint64_t)(uint32_t)be_i32(p) << 32) | (uint64_t)(uint32_t)be_i32(p + 4);
}

static int refuse(void)
{
    g.refused++;
    return 0;
}

static int sensors_size_ok(const lcm_recv_buf_t *rbuf)
{
    return (rbuf->data_size == SENSORS_BYTES) ? 1 : refuse();
}

/* run_control_t: utime, command, then the scenario string (int32 length with its NUL). */
static int run_size_ok(const lcm_recv_buf_t *rbuf)
{
    const uint8_t *d = (const uint8_t *)rbuf->data;
    const unsigned at = FINGERPRINT_BYTES + 8u + 8u + 1u;
    if (rbuf->data_size < RUN_FIXED_BYTES) {
        return refuse();
    }
    const int32_t len = be_i32(d + at);
    if ((len < 1) || (len > SCENARIO_MAX) || (rbuf->data_size != RUN_FIXED_BYTES + (uint32_t)len)
        || (d[at + 4u + (uint32_t)len - 1u] != 0u)) {
        return refuse();
    }
    return 1;
}

static void on_sensors(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    omnitrack_sensors_t m;
    if (!sensors_size_ok(rbuf) || (omnitrack_sensors_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0)) {
        return;
    }
    g.msg.session = (uint64_t)m.session;
    if (m.seq == OT_SENSORS_TICK_SEQ) {
        g.msg.kind = OT_MSG_TICK; /* the board's clock, without readings */
        g.msg.u.tick.utime_us = m.utime;
        g.have_msg = 1;
        return;
    }
    g.msg.kind = OT_MSG_SAMPLE;
    g.msg.u.sample.seq = m.seq;
    g.msg.u.sample.utime_us = m.utime;
    for (int i = 0; i < 3; i++) {
        g.msg.u.sample.encoder[i] = (uint32_t)m.encoder[i]; /* modular: two's-complement counters */
    }
    g.have_msg = 1;
}

static void on_run(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    omnitrack_run_control_t m;
    if (!run_size_ok(rbuf) || (omnitrack_run_control_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0)) {
        return;
    }
    g.msg.session = (uint64_t)m.session;
    if (!g.session_pinned) {
        g.session = (uint64_t)m.session;
    }
    if (m.command == OT_CMD_STOP) {
        g.msg.kind = OT_MSG_STOP;
        g.have_msg = 1;
    } else if (m.command == OT_CMD_RUN) {
        ot_msg_config_t *c = &g.msg.u.config;
        c->tag = tag_of(m.scenario);
        c->steps = m.steps;
        c->robust = m.robust;
        c->trajectory = m.trajectory;
        c->t0_us = to_us(m.t0);
        c->start_us = to_us(m.start_time);
        c->u_limit = to_q20(m.u_limit);
        c->x0.x = to_q20(m.x0[0]);
        c->x0.y = to_q20(m.x0[1]);
        c->x0.th = to_q28_angle(m.x0[2]);
        g.msg.kind = OT_MSG_CONFIG;
        g.have_msg = 1;
    }
    omnitrack_run_control_t_decode_cleanup(&m);
}

static void on_path(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    if (rbuf->data_size < PATH_HEAD_BYTES) {
        (void)refuse();
        return;
    }
    const int32_t announced = be_i32((const uint8_t *)rbuf->data + FINGERPRINT_BYTES + 16u);
    if ((announced < 1) || (announced > (int32_t)OT_PATH_MAX_SEGMENTS)) {
        /* Not decoded at all: announced, it ends the upload void, as a path the firmware cannot hold. */
        g.path_n = announced;
        g.path_next = -1;
        g.path_session = be_u64((const uint8_t *)rbuf->data + FINGERPRINT_BYTES + 8u);
        return;
    }
    omnitrack_path_t m;
    if ((rbuf->data_size != PATH_HEAD_BYTES + (uint32_t)announced * PATH_SEGMENT_BYTES)
        || (omnitrack_path_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0)) {
        (void)refuse();
        return;
    }
    /* More segments than the firmware holds: announce the count, send none; the protocol voids it. */
    g.path_n = m.n_segments;
    const int n = ((m.n_segments >= 1) && (m.n_segments <= (int)OT_PATH_MAX_SEGMENTS)) ? m.n_segments : 0;
    for (int k = 0; k < n; k++) {
        g.seg[k].index = k;
        g.seg[k].duration_us = m.duration_us[k];
        for (int j = 0; j < (int)OT_PATH_COEFFS; j++) {
            g.seg[k].coeff[0][j] = m.x_q20[k][j];
            g.seg[k].coeff[1][j] = m.y_q20[k][j];
            g.seg[k].coeff[2][j] = m.th_q20[k][j];
        }
    }
    g.path_session = (uint64_t)m.session;
    omnitrack_path_t_decode_cleanup(&m);
    g.path_next = -1;
}

/* The next record of a pending path upload, if any. */
static int next_path_record(ot_msg_t *msg)
{
    if (g.path_next == -2) {
        return 0;
    }
    const int32_t held = ((g.path_n >= 1) && (g.path_n <= (int32_t)OT_PATH_MAX_SEGMENTS)) ? g.path_n : 0;
    msg->session = g.path_session;
    if (g.path_next == -1) {
        msg->kind = OT_MSG_PATH_BEGIN;
        msg->u.path_begin.n_segments = g.path_n;
        g.path_next = 0;
    } else if (g.path_next < held) {
        msg->kind = OT_MSG_PATH_SEGMENT;
        msg->u.path_segment = g.seg[g.path_next];
        g.path_next++;
    } else {
        msg->kind = OT_MSG_PATH_END;
        msg->u.path_end.intact = 1u;
        g.path_next = -2;
    }
    return 1;
}

ot_err_t ot_link_init(void)
{
    OT_VERIFY_PTR(g_url);
    OT_VERIFY_PTR(g_prefix);
    if (!(channel(g.ch_sensors, "SENSORS") && channel(g.ch_actuators, "ACTUATORS")
          && channel(g.ch_telemetry, "TELEMETRY") && channel(g.ch_run, "RUN")
          && channel(g.ch_path, "PATH"))) {
        fprintf(stderr, "error: --prefix is too long: channel names hold %d characters\n", CHANNEL_MAX - 1);
        return OT_ERR_ARG;
    }
    g.lcm = lcm_create(g_url);
    if (g.lcm == NULL) {
        fprintf(stderr, "error: cannot open LCM at '%s'\n", g_url);
        return OT_ERR_STATE;
    }
    lcm_subscribe(g.lcm, g.ch_sensors, on_sensors, NULL);
    lcm_subscribe(g.lcm, g.ch_run, on_run, NULL);
    lcm_subscribe(g.lcm, g.ch_path, on_path, NULL);
    return OT_OK;
}

ot_err_t ot_link_receive(ot_msg_t *msg, uint32_t wait_us)
{
    if (ot_link_lcm_take(msg)) {
        return OT_OK;
    }
    /* Block in lcm_handle: the posix board's clock moves only with the plant's messages
     * (samples and clock ticks), so no timeout can fall due between them, and a wait would
     * cost one more system call per message. */
    (void)wait_us;
    if (lcm_handle(g.lcm) != 0) {
        fprintf(stderr, "error: LCM receive failed\n");
        return OT_ERR_STATE;
    }
    if (!ot_link_lcm_take(msg)) {
        msg->kind = OT_MSG_NONE;
    }
    return OT_OK;
}

static void publish(const char *ch, int len)
{
    if (g.lcm == NULL) {
        return; /* no bus: a message injected without one (ot_link_lcm_inject) has no reply */
    }
    if ((len > 0) && (lcm_publish(g.lcm, ch, g.tx, (unsigned)len) != 0)) {
        g.failed = 1;
    }
}

void ot_link_send_bridges(const ot_msg_bridges_t *cmd)
{
    omnitrack_actuators_t m;
    m.utime = cmd->utime_us;
    m.session = (int64_t)g.session;
    m.seq = cmd->seq;
    for (int i = 0; i < 3; i++) {
        m.duty_q20[i] = cmd->duty[i];
        m.pwm_compare[i] = (int32_t)cmd->bridges.compare[i];
        m.direction[i] = cmd->bridges.direction[i];
    }
    m.status = (int32_t)cmd->status;
    publish(g.ch_actuators, omnitrack_actuators_t_encode(g.tx, 0, TX_MAX, &m));
}

void ot_link_send_telemetry(const ot_msg_telemetry_t *t)
{
    omnitrack_telemetry_t m;
    m.utime = t->utime_us;
    m.session = (int64_t)g.session;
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
    publish(g.ch_telemetry, omnitrack_telemetry_t_encode(g.tx, 0, TX_MAX, &m));
}

void ot_link_session(uint64_t session)
{
    (void)session; /* every LCM message carries its session: nothing is implied */
}

void ot_link_deinit(void)
{
    if (g.lcm != NULL) {
        lcm_destroy(g.lcm);
        g.lcm = NULL;
    }
}

int ot_link_lcm_failed(void)
{
    return g.failed;
}

uint32_t ot_link_lcm_refused(void)
{
    return g.refused;
}

void ot_link_lcm_inject(const char *suffix, const void *data, uint32_t size)
{
    lcm_recv_buf_t rbuf;
    memset(&rbuf, 0, sizeof rbuf);
    rbuf.data = (void *)(uintptr_t)data;
    rbuf.data_size = size;
    g.have_msg = 0;
    if (strcmp(suffix, "SENSORS") == 0) {
        on_sensors(&rbuf, suffix, NULL);
    } else if (strcmp(suffix, "RUN") == 0) {
        on_run(&rbuf, suffix, NULL);
    } else if (strcmp(suffix, "PATH") == 0) {
        on_path(&rbuf, suffix, NULL);
    }
}

int ot_link_lcm_take(ot_msg_t *msg)
{
    if (next_path_record(msg)) {
        return 1;
    }
    if (g.have_msg) {
        g.have_msg = 0;
        *msg = g.msg;
        return 1;
    }
    return 0;
}
