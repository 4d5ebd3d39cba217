/* test_ot_app.c: the application through both ways of driving it, against the recording test
 * port: the lock-step event loop (replies echo their sample, repeats and stale samples, gaps,
 * configuration errors that disarm, the repeat filter, all-or-nothing paths, the stop) and the
 * timer-driven tick (ot_app_step on the board's encoders), and the two agreeing step for step. */
#include <string.h>

#include "ot_test_util.h"
#include "ot_loop.h"
#include "ot_pwm.h"
#include "ot_test_loop.h"
#include "ot_test_port.h"

#define DISARMED(s) (((s)&OT_STATUS_DISARMED) != 0u)

static ot_loop_t loop;

static int setup(void **state)
{
    (void)state;
    return tl_init(&loop);
}

static ot_msg_t config_msg(int32_t trajectory, q11_20_t u_limit)
{
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = OT_MSG_CONFIG;
    m.u.config.robust = 1;
    m.u.config.trajectory = trajectory;
    m.u.config.t0_us = 150000000;
    m.u.config.u_limit = u_limit;
    m.u.config.steps = 1000;
    return m;
}

static ot_msg_t sample(int32_t seq, uint32_t c0)
{
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = OT_MSG_SAMPLE;
    m.u.sample.seq = seq;
    m.u.sample.utime_us = (int64_t)seq * 1000;
    m.u.sample.encoder[0] = c0;
    m.u.sample.encoder[1] = 0u - c0;
    m.u.sample.encoder[2] = 2u * c0;
    return m;
}

static ot_msg_t kind_msg(ot_msg_kind_t kind)
{
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = kind;
    return m;
}

static void handle(const ot_msg_t m)
{
    assert_int_equal(ot_proto_handle(&loop.proto, &m), OT_PROTO_CONTINUE);
}

/* A path upload announcing `announced` segments, sending `sent` (x = 2u over 1 s each); the one
 * at bad_index is too short; the link's end says whether it saw the upload intact. */
static void upload(int32_t announced, int32_t sent, int32_t bad_index, uint8_t intact)
{
    ot_msg_t m = kind_msg(OT_MSG_PATH_BEGIN);
    m.u.path_begin.n_segments = announced;
    handle(m);
    for (int32_t k = 0; k < sent; k++) {
        m = kind_msg(OT_MSG_PATH_SEGMENT);
        m.u.path_segment.index = k;
        m.u.path_segment.duration_us = (k == bad_index) ? 10 : 1000000; /* 10 us: too short */
        m.u.path_segment.coeff[0][0] = t_to_q20(2.0 * k);
        m.u.path_segment.coeff[0][1] = t_to_q20(2.0);
        handle(m);
    }
    m = kind_msg(OT_MSG_PATH_END);
    m.u.path_end.intact = intact;
    handle(m);
}

static void test_samples_before_configuration_get_no_answer(void **state)
{
    (void)state;
    handle(sample(0, 0));
    assert_int_equal(tp.n_cmd, 0);
    assert_int_equal(tp.n_tel, 0);
    assert_int_equal(tp.n_bridges, 0);
}

static void test_reply_echoes_repeat_and_stale(void **state)
{
    (void)state;
    handle(config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE));
    handle(sample(0, 0));
    handle(sample(1, 40));
    assert_int_equal(tp.n_cmd, 2);
    assert_int_equal(tp.cmd[1].seq, 1);
    assert_int_equal(tp.cmd[1].utime_us, 1000);
    assert_int_equal(tp.tel[1].seq, 1);
    assert_false(DISARMED(tp.cmd[1].status));
    /* The bridges the board was given are the command the link sent. */
    assert_int_equal(tp.n_bridges, 2);
    assert_memory_equal(&tp.bridges[1], &tp.cmd[1].bridges, sizeof tp.bridges[1]);
    /* The same seq again with the same counts: the stored reply, byte for byte. */
    handle(sample(1, 40));
    assert_int_equal(tp.n_cmd, 3);
    assert_memory_equal(&tp.cmd[2], &tp.cmd[1], sizeof tp.cmd[1]);
    assert_memory_equal(&tp.tel[2], &tp.tel[1], sizeof tp.tel[1]);
    assert_int_equal(tp.n_bridges, 2); /* nothing was computed again */
    /* An older seq is ignored. */
    handle(sample(0, 0));
    assert_int_equal(tp.n_cmd, 3);
    /* A gap is reported and the run goes on. */
    handle(sample(3, 120));
    assert_int_equal(tp.n_cmd, 4);
    assert_true(tp.cmd[3].status & OT_STATUS_ERR_SEQ);
    assert_false(DISARMED(tp.cmd[3].status));
    handle(sample(4, 160));
    assert_false(tp.cmd[4].status & OT_STATUS_ERR_SEQ);
    /* The telemetry carries the command. */
    for (int i = 0; i < 3; i++) {
        assert_int_equal(tp.tel[4].duty[i], tp.cmd[4].duty[i]);
    }
    /* A gap across the int32 wrap is computed without overflow. */
    handle(sample(INT32_MAX, 200));
    assert_true(tp.cmd[5].status & OT_STATUS_ERR_SEQ);
}

static void test_bridges_use_the_board_pwm_period(void **state)
{
    (void)state;
    tp.pwm_period = 8400u; /* another board's timer */
    handle(config_msg(OT_TRAJ_ROSE, OT_Q20_ONE));
    handle(sample(0, 0));
    handle(sample(1, 25));
    ot_bridges_t expect;
    ot_pwm_map_q20(tp.cmd[1].duty, 8400u, &expect);
    assert_memory_equal(&tp.cmd[1].bridges, &expect, sizeof expect);
    assert_true(tp.cmd[1].bridges.compare[0] > 0u);
}

static void test_configuration_errors_disarm(void **state)
{
    (void)state;
    handle(config_msg(OT_TRAJ_ROSE, 0)); /* |u| limit 0: refused */
    handle(sample(0, 0));
    assert_true(DISARMED(tp.cmd[0].status));
    assert_true(tp.cmd[0].status & OT_STATUS_ERR_ARG);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(tp.cmd[0].duty[i], 0);
        assert_int_equal(tp.cmd[0].bridges.compare[i], 0);
    }
    assert_int_equal(tp.n_bridges, 0); /* switched off, never written */
    assert_true(tp.n_off >= 1);
    handle(config_msg(9, OT_Q20_ONE)); /* no such trajectory */
    handle(sample(0, 0));
    assert_true(tp.cmd[1].status & OT_STATUS_ERR_TRAJ);
    assert_true(DISARMED(tp.cmd[1].status));
    handle(config_msg(OT_TRAJ_ROSE, OT_Q20_ONE)); /* a good configuration clears them */
    handle(sample(0, 0));
    assert_false(DISARMED(tp.cmd[2].status));
    /* A wheel jumping 2^30 counts in one period cannot be motion: disarmed. */
    handle(sample(1, 1u << 30));
    assert_true(tp.cmd[3].status & OT_STATUS_ERR_ENCODER);
    assert_true(DISARMED(tp.cmd[3].status));
}

static void test_an_encoder_glitch_is_not_believed_and_latches(void **state)
{
    (void)state;
    const uint32_t max = loop.app.max_step_counts;
    /* 5 m/s of rim travel in 1 ms, in counts of the compiled encoder: a few hundred */
    assert_true(max > 100u && max < 2000u);
    handle(config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE));
    handle(sample(0, 0));
    handle(sample(1, max / 2u)); /* the third wheel moves twice as far: at the limit, believed */
    assert_false(DISARMED(tp.cmd[1].status));
    const ot_pose_q_t before = tp.tel[1].x;
    handle(sample(2, max / 2u + 20000u)); /* a glitch of 20,000 counts */
    assert_true(DISARMED(tp.cmd[2].status));
    assert_true(tp.cmd[2].status & OT_STATUS_ERR_ENCODER);
    assert_memory_equal(&tp.tel[2].x, &before, sizeof before); /* the pose did not jump */
    for (int k = 3; k < 6; k++) {
        handle(sample(k, max / 2u)); /* plausible again, but the fault latches */
        assert_true(DISARMED(tp.cmd[k].status));
        assert_true(tp.cmd[k].status & OT_STATUS_FAILSAFE);
        for (int i = 0; i < 3; i++) {
            /* the default safe state, the brake: both low sides on, the whole period */
            assert_int_equal(tp.cmd[k].bridges.compare[i], tp.pwm_period);
            assert_int_equal(tp.cmd[k].bridges.direction[i], 0);
            assert_int_equal(tp.cmd[k].duty[i], 0);
        }
        assert_memory_equal(&tp.bridges[tp.n_bridges - 1], &tp.cmd[k].bridges, sizeof tp.cmd[k].bridges);
    }
    handle(config_msg(OT_TRAJ_CIRCLE, 2 * OT_Q20_ONE)); /* re-armed by a new configuration */
    handle(sample(0, 0));
    handle(sample(1, 10));
    assert_false(DISARMED(tp.cmd[7].status));
}

static void test_repeated_configuration_is_filtered(void **state)
{
    (void)state;
    ot_msg_t cfg = config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE);
    handle(cfg);
    handle(sample(0, 0));
    handle(sample(1, 100));
    handle(cfg); /* a repeat: the run goes on */
    handle(sample(1, 100));
    assert_int_equal(tp.n_cmd, 3);
    assert_memory_equal(&tp.cmd[2], &tp.cmd[1], sizeof tp.cmd[1]);
    cfg.u.config.tag = 7u; /* another run while this one is live: refused, and reported */
    handle(cfg);
    assert_int_equal(loop.proto.foreign, 1);
    handle(sample(2, 200));
    assert_int_equal(tp.n_cmd, 4);
    assert_true(tp.cmd[3].status & OT_STATUS_FOREIGN);
    assert_false(DISARMED(tp.cmd[3].status)); /* the run goes on as configured */
    handle(sample(3, 300));
    assert_false(tp.cmd[4].status & OT_STATUS_FOREIGN); /* reported once */
    handle(sample(4, 300u + 1000000u));                 /* a glitch trips the supervisor: disarmed */
    assert_true(DISARMED(tp.cmd[5].status));
    handle(cfg); /* disarmed, the new run is taken: reset, a seq of 1 is computed afresh */
    assert_int_equal(loop.proto.configurations, 2);
    handle(sample(1, 100));
    assert_int_equal(tp.n_cmd, 7);
    assert_false(DISARMED(tp.cmd[6].status));
    assert_true(tp.tel[6].x.x != tp.tel[1].x.x || tp.tel[6].x.y != tp.tel[1].x.y);
}

static void test_path_is_all_or_nothing(void **state)
{
    (void)state;
    handle(config_msg(OT_TRAJ_PATH, OT_Q20_ONE));
    handle(sample(0, 0));
    assert_true(DISARMED(tp.cmd[0].status)); /* no path yet */
    upload(2, 2, 1, 1u);                     /* the second segment is refused: nothing loads */
    handle(sample(1, 0));
    assert_true(DISARMED(tp.cmd[1].status));
    upload(3, 2, -1, 1u); /* announced 3, sent 2: nothing loads */
    handle(sample(1, 0));
    assert_true(DISARMED(tp.cmd[2].status));
    upload((int32_t)OT_PATH_MAX_SEGMENTS + 1, 0, -1, 1u); /* more than the firmware holds */
    handle(sample(1, 0));
    assert_true(DISARMED(tp.cmd[3].status));
    ot_msg_t seg = kind_msg(OT_MSG_PATH_SEGMENT); /* a segment outside an upload is ignored */
    seg.u.path_segment.duration_us = 1000000;
    handle(seg);
    handle(kind_msg(OT_MSG_PATH_END));
    upload(2, 2, -1, 0u); /* whole, but the link saw a checksum fail: nothing loads */
    handle(sample(1, 0));
    assert_true(DISARMED(tp.cmd[4].status));
    upload(2, 2, -1, 1u); /* a whole path: the same seq is recomputed with it */
    handle(sample(1, 0));
    assert_false(DISARMED(tp.cmd[5].status));
    assert_true(abs(tp.tel[5].d.pose.x - t_to_q20(0.002)) <= 2);
    assert_true(abs(tp.tel[5].d.vel[0] - t_to_q20(2.0)) <= 2);
}

static void test_lockstep_loop_stops(void **state)
{
    (void)state;
    const ot_msg_t script[] = {
        config_msg(OT_TRAJ_ASTROID, OT_Q20_ONE),
        sample(0, 0),
        kind_msg(OT_MSG_NONE),
        sample(1, 3),
        kind_msg(OT_MSG_STOP),
        sample(2, 6),
    };
    tp.script = script;
    tp.n_script = (int)(sizeof script / sizeof script[0]);
    assert_int_equal(ot_loop_lockstep(&loop), 0);
    assert_int_equal(tp.next, 5); /* nothing read after the stop */
    assert_int_equal(tp.n_cmd, 2);
    assert_int_equal(tp.n_board_init, 1);
    assert_int_equal(tp.n_link_init, 1);
    assert_int_equal(tp.n_link_deinit, 1);
    assert_true(tp.n_off >= 2); /* off at start-up and at the stop */
}

static void test_app_step_unconfigured_keeps_bridges_off(void **state)
{
    (void)state;
    const uint32_t enc[3] = { 10u, 20u, 30u };
    const ot_app_out_t *o = ot_app_step(&loop.app, enc, 0);
    assert_true(DISARMED(o->cmd.status));
    assert_true(o->cmd.status & OT_STATUS_ERR_STATE);
    assert_int_equal(tp.n_bridges, 0);
    assert_int_equal(tp.n_off, 1);
}

static void test_timer_tick_runs_the_law(void **state)
{
    (void)state;
    const ot_msg_t script[] = { config_msg(OT_TRAJ_ROSE, OT_Q20_ONE) };
    tp.script = script;
    tp.n_script = 1;
    tp.end_is_none = 1;
    assert_int_equal(ot_loop_timer_init(&loop), OT_OK);
    assert_int_equal(ot_board_tick_start(1000u, ot_loop_tick, &loop), OT_OK);
    for (int k = 0; k < 5; k++) {
        tp.now_us = (uint64_t)k * 1000u;
        tp.encoder[0] = (uint32_t)k * 7u;
        tp.encoder[1] = 0u - (uint32_t)k * 5u;
        tp.encoder[2] = (uint32_t)k * 3u;
        tp.tick_fn(tp.tick_ctx);
    }
    assert_int_equal(tp.n_bridges, 5);
    assert_int_equal(tp.n_tel, 5);
    assert_int_equal(tp.n_cmd, 0); /* a timer board drives its bridges itself */
    for (int k = 0; k < 5; k++) {
        assert_int_equal(tp.tel[k].seq, k);
        assert_int_equal(tp.tel[k].utime_us, (int64_t)k * 1000);
        assert_false(DISARMED(tp.tel[k].status));
    }
    const ot_msg_t stop[] = { kind_msg(OT_MSG_STOP) };
    tp.script = stop;
    tp.n_script = 1;
    tp.next = 0;
    const int off = tp.n_off;
    tp.tick_fn(tp.tick_ctx);
    assert_true(loop.stopped);
    assert_true(tp.n_off > off);
    assert_int_equal(tp.n_bridges, 5); /* no step after the stop */
    tp.tick_fn(tp.tick_ctx);
    assert_int_equal(tp.n_bridges, 5);
}

static void test_timer_and_lockstep_agree(void **state)
{
    (void)state;
    /* The same encoder counts at the same times, once as lock-step samples and once on the tick:
     * the same duties and bridges, step for step. */
    enum { N = 40 };
    static ot_msg_t script[N + 1];
    script[0] = config_msg(OT_TRAJ_ROSE, OT_Q20_ONE);
    for (int k = 0; k < N; k++) {
        script[k + 1] = sample(k, (uint32_t)(k * k) / 3u);
    }
    for (int k = 0; k <= N; k++) {
        handle(script[k]);
    }
    assert_int_equal(tp.n_cmd, N);
    static ot_msg_bridges_t lockstep[N];
    memcpy(lockstep, tp.cmd, sizeof lockstep);

    assert_int_equal(setup(NULL), 0);
    tp.script = script;
    tp.n_script = 1;
    tp.end_is_none = 1;
    assert_int_equal(ot_loop_timer_init(&loop), OT_OK);
    for (int k = 0; k < N; k++) {
        tp.now_us = (uint64_t)script[k + 1].u.sample.utime_us;
        memcpy(tp.encoder, script[k + 1].u.sample.encoder, sizeof tp.encoder);
        ot_loop_tick(&loop);
    }
    assert_int_equal(tp.n_bridges, N);
    for (int k = 0; k < N; k++) {
        assert_memory_equal(tp.tel[k].duty, lockstep[k].duty, sizeof lockstep[k].duty);
        assert_memory_equal(&tp.bridges[k], &lockstep[k].bridges, sizeof tp.bridges[k]);
    }
}

static void test_a_board_with_counters_refuses_samples(void **state)
{
    (void)state;
    /* A bus must not speak for a timer board's encoders: samples and clock ticks are foreign,
     * run no step, move no clock, and the tick still steps on the board's own counters. */
    ot_msg_t tick = kind_msg(OT_MSG_TICK);
    tick.u.tick.utime_us = 500000;
    const ot_msg_t script[] = { config_msg(OT_TRAJ_ROSE, OT_Q20_ONE), sample(0, 40000u), tick };
    tp.script = script;
    tp.n_script = 3;
    tp.end_is_none = 1;
    tp.follow = 1;
    assert_int_equal(ot_loop_timer_init(&loop), OT_OK);
    ot_loop_tick(&loop);
    assert_int_equal(loop.proto.foreign, 2u);
    assert_int_equal(tp.now_us, 0u);
    assert_int_equal(tp.n_cmd, 0);
    assert_int_equal(tp.n_bridges, 1); /* the tick's own step, on counters of 0 */
    assert_int_equal(tp.n_tel, 1);
    assert_false(DISARMED(tp.tel[0].status));
}

static void test_a_board_on_link_samples_ticks_as_lockstep(void **state)
{
    (void)state;
    /* A PIL image: the same messages, delivered a few per tick, give the commands of the
     * lock-step loop, command for command; the tick runs no step of its own, and the watchdog
     * watches the samples (20 ms of their time), not heartbeats. */
    enum { N = 40 };
    static ot_msg_t script[N + 3];
    script[0] = config_msg(OT_TRAJ_ROSE, OT_Q20_ONE);
    for (int k = 0; k < N; k++) {
        script[k + 1] = sample(k, (uint32_t)(k * k) / 3u);
    }
    ot_msg_t tick = kind_msg(OT_MSG_TICK);
    tick.u.tick.utime_us = (int64_t)(N - 1) * 1000 + 25000; /* 25 ms after the last sample */
    script[N + 1] = tick;
    script[N + 2] = kind_msg(OT_MSG_STOP);
    tp.follow = 1;
    tp.script = script;
    tp.n_script = N + 3;
    assert_int_equal(ot_loop_lockstep(&loop), 0);
    const int n_lockstep = tp.n_cmd;
    assert_int_equal(n_lockstep, N + 1); /* every sample, and the tick after the trip */
    static ot_msg_bridges_t lockstep[N + 2];
    memcpy(lockstep, tp.cmd, sizeof(ot_msg_bridges_t) * (size_t)n_lockstep);

    assert_int_equal(setup(NULL), 0);
    tp.follow = 1;
    tp.link_sensors = 1;
    tp.script = script;
    tp.n_script = N + 3;
    tp.end_is_none = 1;
    assert_int_equal(ot_loop_timer_init(&loop), OT_OK);
    assert_false(loop.proto.heartbeat_contact);
    for (int k = 0; k < N; k++) {
        ot_loop_tick(&loop); /* at most OT_LOOP_MSGS_PER_TICK each */
    }
    assert_int_equal(tp.n_bridges, n_lockstep);
    assert_int_equal(tp.n_cmd, n_lockstep);
    for (int k = 0; k < n_lockstep; k++) {
        assert_memory_equal(&tp.cmd[k], &lockstep[k], sizeof lockstep[k]);
    }
    assert_true((tp.cmd[n_lockstep - 1].status & OT_STATUS_FAULT_LINK) != 0u);
    assert_true(loop.stopped);
}

static void test_a_step_marks_its_stages_in_order(void **state)
{
    (void)state;
    handle(config_msg(OT_TRAJ_ROSE, OT_Q20_ONE));
    handle(sample(0, 0u));
    handle(sample(1, 3u));
    assert_int_equal(tp.n_marks, 2 * OT_BOARD_MARKS);
    for (int k = 0; k < tp.n_marks; k++) {
        assert_int_equal(tp.marks[k], (ot_board_mark_t)(k % OT_BOARD_MARKS));
    }
}

static void test_a_run_the_tick_drives_is_not_reconfigured_under_it(void **state)
{
    (void)state;
    /* On a timer board the run is live once the tick drives the bridges: another configuration
     * is foreign, as in lock-step, until the run is disarmed. */
    ot_msg_t other = config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE);
    other.u.config.tag = 7;
    const ot_msg_t script[] = { config_msg(OT_TRAJ_ROSE, OT_Q20_ONE), other };
    tp.script = script;
    tp.n_script = 1;
    tp.end_is_none = 1;
    assert_int_equal(ot_loop_timer_init(&loop), OT_OK);
    ot_loop_tick(&loop);
    assert_false(DISARMED(tp.tel[0].status));
    tp.n_script = 2;
    ot_loop_tick(&loop);
    assert_int_equal(loop.proto.foreign, 1u);
    assert_int_equal(loop.proto.configurations, 1u);
    assert_int_equal(loop.app.config.trajectory, OT_TRAJ_ROSE);
}

/* One run of `steps` samples on the circle from rest, the robot held still (the set point runs
 * away, the feedback grows): every command and telemetry record, in `cmd` and `tel`. */
#define TS_STEPS 3000
static ot_msg_bridges_t ts_cmd[2][TS_STEPS];
static ot_msg_telemetry_t ts_tel[2][TS_STEPS];

static void held_run(q11_20_t limit, int32_t time_scaling, ot_msg_bridges_t *cmd, ot_msg_telemetry_t *tel)
{
    assert_int_equal(setup(NULL), 0);
    tp.wrap = 1;
    ot_msg_t c = config_msg(OT_TRAJ_CIRCLE, limit);
    c.u.config.options.time_scaling = time_scaling;
    c.u.config.steps = TS_STEPS;
    handle(c);
    for (int32_t k = 0; k < TS_STEPS; k++) {
        handle(sample(k, 0));
        cmd[k] = tp.cmd[tp.n_cmd - 1];
        tel[k] = tp.tel[tp.n_tel - 1];
    }
}

/* With a limit the law never reaches, the scaled clock stays the wall clock: every command and
 * every telemetry record is the unscaled run's, bit for bit. */
static void test_time_scaling_changes_nothing_within_the_limit(void **state)
{
    (void)state;
    const q11_20_t lifted = (q11_20_t)100 << 20;
    held_run(lifted, 0, ts_cmd[0], ts_tel[0]);
    held_run(lifted, 1, ts_cmd[1], ts_tel[1]);
    for (int k = 0; k < TS_STEPS; k++) {
        assert_memory_equal(&ts_cmd[1][k], &ts_cmd[0][k], sizeof ts_cmd[0][k]);
        assert_memory_equal(&ts_tel[1][k], &ts_tel[0][k], sizeof ts_tel[0][k]);
        assert_int_equal(ts_tel[1][k].path_lag_us, 0);
    }
    /* and the run did ask for more than the supply: the 12 V limit would have clipped it */
    double peak = 0.0;
    for (int i = 0; i < 3; i++) {
        peak = fmax(peak, fabs(t_q20(ts_tel[0][TS_STEPS - 1].u[i])));
    }
    assert_true(peak > 1.0);
}

/* At the supply limit the clock falls behind: the lag grows, never shrinks, and each step's X_d is
 * the path's pose at the wall time less the lag the telemetry reports; its velocity is the path's
 * scaled down. The unscaled run saturates where the scaled one keeps within the limit longer. */
static void test_time_scaling_slows_the_path_at_the_limit(void **state)
{
    (void)state;
    held_run(OT_Q20_ONE, 0, ts_cmd[0], ts_tel[0]);
    held_run(OT_Q20_ONE, 1, ts_cmd[1], ts_tel[1]);
    int sat[2] = { 0, 0 };
    int64_t last = 0;
    ot_traj_t tr;
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_CIRCLE, OT_CIRCLE_PERIOD_US, 0, NULL), OT_OK);
    for (int k = 0; k < TS_STEPS; k++) {
        for (int r = 0; r < 2; r++) {
            sat[r] += (ts_cmd[r][k].status & (OT_STATUS_SAT_U1 | OT_STATUS_SAT_U2 | OT_STATUS_SAT_U3)) != 0u;
            assert_false(DISARMED(ts_cmd[r][k].status));
        }
        assert_int_equal(ts_tel[0][k].path_lag_us, 0);
        const int64_t lag = ts_tel[1][k].path_lag_us;
        assert_true(lag >= last);
        last = lag;
        ot_traj_point_t d;
        assert_int_equal(ot_traj_eval_q20(&tr, ts_tel[1][k].utime_us - lag, &d), OT_OK);
        assert_memory_equal(&ts_tel[1][k].d.pose, &d.pose, sizeof d.pose);
        for (int i = 0; i < 2; i++) {
            assert_true(abs(ts_tel[1][k].d.vel[i]) <= abs(d.vel[i]));
        }
    }
    print_message("held robot, 3 s on the circle at the 12 V limit: saturated %d steps unscaled, %d scaled; "
                  "the path %lld us behind\n",
                  sat[0], sat[1], (long long)last);
    assert_true(last > 50000); /* a twentieth of a second lost, at least */
    assert_true(sat[1] < sat[0]);
    /* the commands differ once the clock has slowed */
    assert_memory_not_equal(&ts_cmd[1][TS_STEPS - 1], &ts_cmd[0][TS_STEPS - 1], sizeof ts_cmd[0][0]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_samples_before_configuration_get_no_answer, setup),
        cmocka_unit_test_setup(test_reply_echoes_repeat_and_stale, setup),
        cmocka_unit_test_setup(test_bridges_use_the_board_pwm_period, setup),
        cmocka_unit_test_setup(test_configuration_errors_disarm, setup),
        cmocka_unit_test_setup(test_an_encoder_glitch_is_not_believed_and_latches, setup),
        cmocka_unit_test_setup(test_repeated_configuration_is_filtered, setup),
        cmocka_unit_test_setup(test_path_is_all_or_nothing, setup),
        cmocka_unit_test_setup(test_lockstep_loop_stops, setup),
        cmocka_unit_test_setup(test_app_step_unconfigured_keeps_bridges_off, setup),
        cmocka_unit_test_setup(test_timer_tick_runs_the_law, setup),
        cmocka_unit_test_setup(test_timer_and_lockstep_agree, setup),
        cmocka_unit_test_setup(test_a_board_with_counters_refuses_samples, setup),
        cmocka_unit_test_setup(test_a_board_on_link_samples_ticks_as_lockstep, setup),
        cmocka_unit_test_setup(test_a_step_marks_its_stages_in_order, setup),
        cmocka_unit_test_setup(test_a_run_the_tick_drives_is_not_reconfigured_under_it, setup),
        cmocka_unit_test(test_time_scaling_changes_nothing_within_the_limit),
        cmocka_unit_test(test_time_scaling_slows_the_path_at_the_limit),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
