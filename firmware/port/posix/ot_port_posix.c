/* ot_port_posix.c: ot_hal.h for a process on the bench. Samples and commands arrive over LCM
 * (sensors_t, run_control_t, path_t) and the replies leave over LCM (actuators_t, telemetry_t).
 * Host-side: doubles appear only in converting run_control_t and telemetry_t. */
#define _POSIX_C_SOURCE 200809L
#include "ot_port_posix.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include <lcm/lcm.h>

#include "omnitrack_actuators_t.h"
#include "omnitrack_path_t.h"
#include "omnitrack_run_control_t.h"
#include "omnitrack_sensors_t.h"
#include "omnitrack_telemetry_t.h"
#include "ot_hal.h"
#include "ot_trig.h"

#define CHANNEL_MAX 160
#define TX_MAX 1024

static struct {
    lcm_t *lcm;
    char ch_sensors[CHANNEL_MAX], ch_actuators[CHANNEL_MAX], ch_telemetry[CHANNEL_MAX];
    char ch_run[CHANNEL_MAX], ch_path[CHANNEL_MAX];
    ot_hal_event_t ev;            /* the event the last lcm_handle produced */
    int have_ev;
    int failed;
    omnitrack_run_control_t last_run; /* to drop the bench's repeats of one configuration */
    char last_scenario[256];
    int have_run;
    ot_path_segment_t seg[OT_PATH_MAX_SEGMENTS];
    uint8_t tx[TX_MAX];           /* encode buffer: no allocation per step */
} g;

static const char *g_url;
static const char *g_prefix;

void ot_port_posix_configure(const char *lcm_url, const char *prefix)
{
    g_url = lcm_url;
    g_prefix = prefix;
}

static int channel(char *dst, const char *suffix)
{
    const int n = snprintf(dst, CHANNEL_MAX, "%s%s", g_prefix, suffix);
    return (n > 0) && (n < CHANNEL_MAX);
}

static q11_20_t to_q20(double v)
{
    if (!isfinite(v)) { return 0; }
    const double s = v * (double)OT_Q20_ONE;
    if (s > 2147483647.0) { return INT32_MAX; }
    if (s < -2147483648.0) { return INT32_MIN; }
    return (q11_20_t)llround(s);
}

static q3_28_t to_q28_angle(double rad)
{
    if (!isfinite(rad)) { return 0; }
    const double w = remainder(rad, 2.0 * 3.14159265358979323846);   /* [-pi, pi] */
    return ot_wrap_q28((q3_28_t)llround(w * 268435456.0));
}

static int64_t to_us(double s)
{
    return (isfinite(s) && (fabs(s) < 1e12)) ? (int64_t)llround(s * 1e6) : INT64_MIN / 2;
}

static double from_q20(q11_20_t v) { return (double)v / (double)OT_Q20_ONE; }
static double from_q28(q3_28_t v) { return (double)v / 268435456.0; }

static void on_sensors(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    omnitrack_sensors_t m;
    if (omnitrack_sensors_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0) {
        return;
    }
    g.ev.kind = OT_HAL_EV_SENSORS;
    g.ev.u.sensors.seq = m.seq;
    g.ev.u.sensors.utime_us = m.utime;
    for (int i = 0; i < 3; i++) {
        g.ev.u.sensors.encoder[i] = (uint32_t)m.encoder[i];   /* modular: two's-complement counters */
    }
    g.have_ev = 1;
}

static int same_run(const omnitrack_run_control_t *a, const omnitrack_run_control_t *b, const char *b_scenario)
{
    return (a->command == b->command) && (a->robust == b->robust) && (a->trajectory == b->trajectory)
        && (a->t0 == b->t0) && (a->start_time == b->start_time) && (a->u_limit == b->u_limit)
        && (a->x0[0] == b->x0[0]) && (a->x0[1] == b->x0[1]) && (a->x0[2] == b->x0[2])
        && (a->steps == b->steps) && (strcmp(a->scenario, b_scenario) == 0);
}

static void on_run(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    omnitrack_run_control_t m;
    if (omnitrack_run_control_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0) {
        return;
    }
    if (m.command == 2) {
        g.ev.kind = OT_HAL_EV_STOP;
        g.have_ev = 1;
    } else if ((m.command == 1) && !(g.have_run && same_run(&m, &g.last_run, g.last_scenario))) {
        g.last_run = m;
        snprintf(g.last_scenario, sizeof g.last_scenario, "%s", m.scenario);
        g.last_run.scenario = NULL;
        g.have_run = 1;
        ot_hal_run_t *r = &g.ev.u.run;
        r->robust = (m.robust != 0) ? 1u : 0u;
        r->trajectory = (uint8_t)m.trajectory;
        r->t0_us = to_us(m.t0);
        r->start_us = to_us(m.start_time);
        r->u_limit = to_q20(m.u_limit);
        r->x0.x = to_q20(m.x0[0]);
        r->x0.y = to_q20(m.x0[1]);
        r->x0.th = to_q28_angle(m.x0[2]);
        g.ev.kind = OT_HAL_EV_RUN;
        g.have_ev = 1;
    }
    omnitrack_run_control_t_decode_cleanup(&m);
}

static void on_path(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    omnitrack_path_t m;
    if (omnitrack_path_t_decode(rbuf->data, 0, (int)rbuf->data_size, &m) < 0) {
        return;
    }
    /* An oversized or empty upload becomes an empty path, which the run then refuses. */
    const int n = ((m.n_segments >= 1) && (m.n_segments <= (int)OT_PATH_MAX_SEGMENTS)) ? m.n_segments : 0;
    for (int k = 0; k < n; k++) {
        g.seg[k].duration_us = (m.duration_us[k] > 0) ? (uint32_t)m.duration_us[k] : 0u;
        for (int j = 0; j < (int)OT_PATH_COEFFS; j++) {
            g.seg[k].coeff[0][j] = m.x_q20[k][j];
            g.seg[k].coeff[1][j] = m.y_q20[k][j];
            g.seg[k].coeff[2][j] = m.th_q20[k][j];
        }
    }
    omnitrack_path_t_decode_cleanup(&m);
    g.ev.kind = OT_HAL_EV_PATH;
    g.ev.u.path.seg = g.seg;
    g.ev.u.path.n = (uint16_t)n;
    g.have_ev = 1;
}

ot_err_t ot_hal_init(void)
{
    OT_VERIFY_PTR(g_url);
    OT_VERIFY_PTR(g_prefix);
    OT_VERIFY(channel(g.ch_sensors, "SENSORS") && channel(g.ch_actuators, "ACTUATORS")
              && channel(g.ch_telemetry, "TELEMETRY") && channel(g.ch_run, "RUN") && channel(g.ch_path, "PATH"),
              OT_ERR_ARG);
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

ot_err_t ot_hal_wait_event(ot_hal_event_t *ev)
{
    /* Block in lcm_handle: a timeout would cost one more select per message, and the process
     * has nothing to do between messages (the bench ends it with a stop or a signal). */
    g.have_ev = 0;
    if (lcm_handle(g.lcm) != 0) {
        fprintf(stderr, "error: LCM receive failed\n");
        return OT_ERR_STATE;
    }
    ev->kind = OT_HAL_EV_NONE;
    if (g.have_ev) {
        *ev = g.ev;
    }
    return OT_OK;
}

static void publish(const char *ch, int len)
{
    if ((len > 0) && (lcm_publish(g.lcm, ch, g.tx, (unsigned)len) != 0)) {
        g.failed = 1;
    }
}

void ot_hal_bridges_write(const ot_hal_bridges_t *cmd)
{
    omnitrack_actuators_t m;
    m.utime = cmd->utime_us;
    m.seq = cmd->seq;
    for (int i = 0; i < 3; i++) {
        m.duty_q20[i] = cmd->duty[i];
        m.pwm_compare[i] = (int32_t)cmd->compare[i];
        m.direction[i] = cmd->direction[i];
    }
    m.status = (int32_t)cmd->status;
    publish(g.ch_actuators, omnitrack_actuators_t_encode(g.tx, 0, TX_MAX, &m));
}

void ot_hal_bridges_off(void)
{
    /* On the bench there is no bridge to switch: the plant holds the last command until the
     * next one, and a run only ends after its last step. */
}

void ot_hal_telemetry_send(const ot_hal_telemetry_t *t)
{
    omnitrack_telemetry_t m;
    m.utime = t->utime_us;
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

void ot_hal_deinit(void)
{
    if (g.lcm != NULL) {
        lcm_destroy(g.lcm);
        g.lcm = NULL;
    }
}

int ot_port_posix_failed(void)
{
    return g.failed;
}
