/* test_ot_app.c: the application loop against a recording stand-in of ot_hal.h: replies echo
 * their sample, repeats and stale samples, sequence gaps, configuration errors that disarm,
 * a path that trails its run, and the stop. */
#include <string.h>

#include "ot_test_util.h"
#include "ot_app.h"

#define MAX_OUT 64
#define DISARMED(s) (((s) & OT_STATUS_DISARMED) != 0u)

static struct {
    ot_hal_bridges_t cmd[MAX_OUT];
    ot_hal_telemetry_t tel[MAX_OUT];
    int n_cmd, n_tel, n_off, n_init, n_deinit;
    const ot_hal_event_t *script;
    int n_script, next;
} hal;

ot_err_t ot_hal_init(void) { hal.n_init++; return OT_OK; }
void ot_hal_deinit(void) { hal.n_deinit++; }
void ot_hal_bridges_off(void) { hal.n_off++; }
void ot_hal_bridges_write(const ot_hal_bridges_t *cmd) { assert_true(hal.n_cmd < MAX_OUT); hal.cmd[hal.n_cmd++] = *cmd; }
void ot_hal_telemetry_send(const ot_hal_telemetry_t *t) { assert_true(hal.n_tel < MAX_OUT); hal.tel[hal.n_tel++] = *t; }
ot_err_t ot_hal_wait_event(ot_hal_event_t *ev)
{
    assert_true(hal.next < hal.n_script);       /* the loop must stop at the scripted stop */
    *ev = hal.script[hal.next++];
    return OT_OK;
}

static ot_app_t app;

static int setup(void **state)
{
    (void)state;
    memset(&hal, 0, sizeof hal);
    memset(&app, 0, sizeof app);
    return ot_app_init(&app) == OT_OK ? 0 : -1;
}

static ot_hal_event_t run_ev(uint8_t trajectory, q11_20_t u_limit)
{
    ot_hal_event_t ev;
    memset(&ev, 0, sizeof ev);
    ev.kind = OT_HAL_EV_RUN;
    ev.u.run.robust = 1;
    ev.u.run.trajectory = trajectory;
    ev.u.run.t0_us = 150000000;
    ev.u.run.u_limit = u_limit;
    return ev;
}

static ot_hal_event_t sample(int32_t seq, uint32_t c0)
{
    ot_hal_event_t ev;
    memset(&ev, 0, sizeof ev);
    ev.kind = OT_HAL_EV_SENSORS;
    ev.u.sensors.seq = seq;
    ev.u.sensors.utime_us = (int64_t)seq * 1000;
    ev.u.sensors.encoder[0] = c0;
    ev.u.sensors.encoder[1] = 0u - c0;
    ev.u.sensors.encoder[2] = 2u * c0;
    return ev;
}

static void handle(const ot_hal_event_t ev) { assert_int_equal(ot_app_handle(&app, &ev), 0); }

static void test_samples_before_configuration_get_no_answer(void **state)
{
    (void)state;
    handle(sample(0, 0));
    assert_int_equal(hal.n_cmd, 0);
    assert_int_equal(hal.n_tel, 0);
}

static void test_reply_echoes_repeat_and_stale(void **state)
{
    (void)state;
    handle(run_ev(OT_TRAJ_CIRCLE, OT_Q20_ONE));
    handle(sample(0, 0));
    handle(sample(1, 40));
    assert_int_equal(hal.n_cmd, 2);
    assert_int_equal(hal.cmd[1].seq, 1);
    assert_int_equal(hal.cmd[1].utime_us, 1000);
    assert_int_equal(hal.tel[1].seq, 1);
    assert_false(DISARMED(hal.cmd[1].status));
    /* The same seq again, even with other counts: the stored reply, byte for byte. */
    handle(sample(1, 4000));
    assert_int_equal(hal.n_cmd, 3);
    assert_memory_equal(&hal.cmd[2], &hal.cmd[1], sizeof hal.cmd[1]);
    assert_memory_equal(&hal.tel[2], &hal.tel[1], sizeof hal.tel[1]);
    /* An older seq is ignored. */
    handle(sample(0, 0));
    assert_int_equal(hal.n_cmd, 3);
    /* A gap is reported and the run goes on. */
    handle(sample(3, 120));
    assert_int_equal(hal.n_cmd, 4);
    assert_true(hal.cmd[3].status & OT_STATUS_ERR_SEQ);
    assert_false(DISARMED(hal.cmd[3].status));
    handle(sample(4, 160));
    assert_false(hal.cmd[4].status & OT_STATUS_ERR_SEQ);
    /* The telemetry carries the command. */
    for (int i = 0; i < 3; i++) { assert_int_equal(hal.tel[4].duty[i], hal.cmd[4].duty[i]); }
}

static void test_configuration_errors_disarm(void **state)
{
    (void)state;
    handle(run_ev(OT_TRAJ_ROSE, 0));            /* |u| limit 0: refused */
    handle(sample(0, 0));
    assert_true(DISARMED(hal.cmd[0].status));
    assert_true(hal.cmd[0].status & OT_STATUS_ERR_ARG);
    for (int i = 0; i < 3; i++) { assert_int_equal(hal.cmd[0].duty[i], 0); }
    handle(run_ev(9, OT_Q20_ONE));               /* no such trajectory */
    handle(sample(0, 0));
    assert_true(hal.cmd[1].status & OT_STATUS_ERR_TRAJ);
    assert_true(DISARMED(hal.cmd[1].status));
    handle(run_ev(OT_TRAJ_ROSE, OT_Q20_ONE));   /* a good configuration clears them */
    handle(sample(0, 0));
    assert_false(DISARMED(hal.cmd[2].status));
    /* A wheel jumping 2^30 counts in one period: odometry overflow, disarmed. */
    handle(sample(1, 1u << 30));
    assert_true(hal.cmd[3].status & OT_STATUS_ERR_ODOMETRY);
    assert_true(DISARMED(hal.cmd[3].status));
}

static void test_path_after_its_run(void **state)
{
    (void)state;
    static ot_path_segment_t seg[2];
    memset(seg, 0, sizeof seg);
    seg[0].duration_us = 1000000;
    seg[0].coeff[0][1] = t_to_q20(2.0);          /* x = 2u over 1 s */
    seg[1].duration_us = 10;                     /* too short: the whole upload is refused */
    handle(run_ev(OT_TRAJ_PATH, OT_Q20_ONE));
    handle(sample(0, 0));
    assert_true(DISARMED(hal.cmd[0].status));
    ot_hal_event_t ev = { .kind = OT_HAL_EV_PATH };
    ev.u.path.seg = seg;
    ev.u.path.n = 2;
    handle(ev);
    handle(sample(1, 0));
    assert_true(DISARMED(hal.cmd[1].status));
    ev.u.path.n = 1;
    handle(ev);
    handle(sample(1, 0));                        /* the same seq is recomputed with the new path */
    assert_false(DISARMED(hal.cmd[2].status));
    assert_true(abs(hal.tel[2].d.pose.x - t_to_q20(0.002)) <= 2);
    assert_true(abs(hal.tel[2].d.vel[0] - t_to_q20(2.0)) <= 2);
}

static void test_run_loop_stops(void **state)
{
    (void)state;
    const ot_hal_event_t script[] = {
        run_ev(OT_TRAJ_ASTROID, OT_Q20_ONE), sample(0, 0), { .kind = OT_HAL_EV_NONE }, sample(1, 3),
        { .kind = OT_HAL_EV_STOP }, sample(2, 6),
    };
    hal.script = script;
    hal.n_script = (int)(sizeof script / sizeof script[0]);
    assert_int_equal(ot_app_run(&app), 0);
    assert_int_equal(hal.next, 5);               /* nothing read after the stop */
    assert_int_equal(hal.n_cmd, 2);
    assert_int_equal(hal.n_init, 1);
    assert_int_equal(hal.n_deinit, 1);
    assert_true(hal.n_off >= 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_samples_before_configuration_get_no_answer, setup),
        cmocka_unit_test_setup(test_reply_echoes_repeat_and_stale, setup),
        cmocka_unit_test_setup(test_configuration_errors_disarm, setup),
        cmocka_unit_test_setup(test_path_after_its_run, setup),
        cmocka_unit_test_setup(test_run_loop_stops, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
