/* test_ot_safety.c: the safety supervisor through the protocol and both loops, against the
 * recording test port, in the port's own board time: the link watchdog in lock-step (trips
 * 20 ms after the last sample, reports the safe state unsolicited within two periods), the
 * heartbeat watchdog on the timer tick, the safe states (coast, brake, decelerate and hold),
 * latching until re-arm, the stall and tracking checks, sessions and second senders. */
#include <string.h>

#include "ot_test_util.h"
#include "ot_loop.h"
#include "ot_test_loop.h"
#include "ot_test_port.h"

#define DISARMED(s) (((s)&OT_STATUS_DISARMED) != 0u)
#define FAILSAFE(s) (((s)&OT_STATUS_FAILSAFE) != 0u)
#define PERIOD_US   1000u

static ot_loop_t loop;

static int setup(void **state)
{
    (void)state;
    return tl_init(&loop);
}

static ot_msg_t msg(ot_msg_kind_t kind)
{
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = kind;
    return m;
}

static ot_msg_t config_msg(int32_t trajectory, q11_20_t u_limit)
{
    ot_msg_t m = msg(OT_MSG_CONFIG);
    m.u.config.robust = 1;
    m.u.config.trajectory = trajectory;
    m.u.config.t0_us = 150000000;
    m.u.config.u_limit = u_limit;
    m.u.config.steps = 100000;
    return m;
}

static ot_msg_t sample(int32_t seq, uint32_t c0, uint32_t c1, uint32_t c2)
{
    ot_msg_t m = msg(OT_MSG_SAMPLE);
    m.u.sample.seq = seq;
    m.u.sample.utime_us = (int64_t)seq * PERIOD_US;
    m.u.sample.encoder[0] = c0;
    m.u.sample.encoder[1] = c1;
    m.u.sample.encoder[2] = c2;
    return m;
}

static void handle(const ot_msg_t m)
{
    assert_int_equal(ot_proto_handle(&loop.proto, &m), OT_PROTO_CONTINUE);
}

static void set_safety(uint8_t safe_state, uint32_t stall_us, q11_20_t track)
{
    ot_safety_config_t c;
    ot_app_safety_defaults(&loop.app, &c);
    c.safe_state = safe_state;
    c.stall_time_us = stall_us;
    c.track_error_limit = track;
    assert_int_equal(ot_app_set_safety(&loop.app, &c), OT_OK);
}

static void assert_brake(const ot_bridges_t *b)
{
    for (int i = 0; i < 3; i++) {
        assert_int_equal(b->compare[i], tp.pwm_period);
        assert_int_equal(b->direction[i], 0);
    }
}

/* Runs the lock-step loop over config, two samples, `silent` waits without a message, a stop. */
static void run_silence(int silent)
{
    static ot_msg_t script[64];
    assert_true(silent + 4 <= 64);
    int n = 0;
    script[n++] = config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE);
    script[n++] = sample(0, 0u, 0u, 0u);
    script[n++] = sample(1, 3u, 0u - 3u, 0u);
    for (int k = 0; k < silent; k++) {
        script[n++] = msg(OT_MSG_NONE);
    }
    script[n++] = msg(OT_MSG_STOP);
    tp.script = script;
    tp.n_script = n;
    tp.now_us = 5000000u; /* any origin: only differences of board time count */
    assert_int_equal(ot_loop_lockstep(&loop), 0);
}

static void test_link_watchdog_trips_within_two_periods(void **state)
{
    (void)state;
    run_silence(19); /* 19 ms of silence: within the 20 ms timeout */
    assert_int_equal(tp.n_cmd, 2);
    assert_int_equal(loop.app.safety.tripped, 0u);

    assert_int_equal(setup(NULL), 0);
    run_silence(30);
    assert_int_equal(tp.n_cmd, 3); /* the two answers and one unsolicited safe command */
    const ot_msg_bridges_t *c = &tp.cmd[2];
    assert_int_equal(c->seq, OT_ACTUATORS_UNSOLICITED_SEQ);
    assert_true(FAILSAFE(c->status) && DISARMED(c->status));
    assert_true(c->status & OT_STATUS_FAULT_LINK);
    assert_brake(&c->bridges);
    assert_memory_equal(&tp.bridges[tp.n_bridges - 1], &c->bridges, sizeof c->bridges);
    /* Its time: the last sample's plus the board time that passed, 20 ms and at most 2 periods more. */
    const int64_t late = c->utime_us - (int64_t)PERIOD_US;
    assert_true(late >= 20000 && late <= 20000 + 2 * (int64_t)PERIOD_US);
    assert_int_equal(loop.app.safety.trip_us - loop.app.safety.last_contact_us, (uint64_t)late);
}

static void test_clock_ticks_drive_a_lock_step_board_and_are_answered(void **state)
{
    (void)state;
    /* A lock-step board's clock is the samples' time; in place of lost samples the plant sends
     * clock ticks, each answered with the bridges as driven: held, then the safe state. */
    tp.follow = 1;
    tp.wrap = 1;
    handle(config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE));
    for (int k = 0; k < 10; k++) {
        handle(sample(k, 3u * (uint32_t)k, 0u, 0u));
    }
    const ot_msg_bridges_t held = loop.proto.last_cmd;
    int tripped_at = -1;
    for (int k = 10; k < 40; k++) {
        ot_msg_t t = msg(OT_MSG_TICK);
        t.u.tick.utime_us = (int64_t)k * PERIOD_US;
        const int before = tp.n_cmd;
        handle(t);
        ot_proto_poll(&loop.proto);             /* the loop polls after each message: nothing more to send */
        assert_int_equal(tp.n_cmd, before + 1); /* exactly one answer per tick */
        const ot_msg_bridges_t *c = &tp.cmd[(tp.n_cmd - 1) % TP_MAX_OUT];
        assert_int_equal(c->seq, OT_ACTUATORS_UNSOLICITED_SEQ);
        assert_int_equal(c->utime_us, t.u.tick.utime_us);
        if (FAILSAFE(c->status)) {
            if (tripped_at < 0) {
                tripped_at = k;
            }
            assert_brake(&c->bridges);
        } else {
            assert_memory_equal(&c->bridges, &held.bridges, sizeof held.bridges);
        }
    }
    /* The last sample was step 9 (9 ms): 20 ms later, at the tick of step 29, exactly. */
    assert_int_equal(tripped_at, 29);
    assert_true(loop.app.safety.tripped & OT_STATUS_FAULT_LINK);
    /* Samples after the cut are answered in the safe state, latched. */
    handle(sample(40, 120u, 0u, 0u));
    assert_true(FAILSAFE(loop.proto.last_cmd.status) && DISARMED(loop.proto.last_cmd.status));
}

static void test_heartbeats_do_not_stand_in_for_samples_in_lock_step(void **state)
{
    (void)state;
    /* A lock-step board watches the samples: the bench's heartbeats go on during a cut, and
     * the watchdog still trips 20 ms after the last sample. */
    tp.follow = 1;
    tp.wrap = 1;
    handle(config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE));
    handle(sample(0, 0u, 0u, 0u));
    int tripped_at = -1;
    for (int k = 1; (k < 40) && (tripped_at < 0); k++) {
        handle(msg(OT_MSG_HEARTBEAT));
        ot_msg_t t = msg(OT_MSG_TICK);
        t.u.tick.utime_us = (int64_t)k * PERIOD_US;
        handle(t);
        if (loop.app.safety.tripped & OT_STATUS_FAULT_LINK) {
            tripped_at = k;
        }
    }
    assert_int_equal(tripped_at, 20);
}

static void test_the_watchdog_counts_board_time_not_messages(void **state)
{
    (void)state;
    /* A flood of foreign messages is no contact: the watchdog still trips on time. */
    static ot_msg_t script[128];
    int n = 0;
    ot_msg_t cfg = config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE);
    cfg.session = 0x51u;
    script[n++] = cfg;
    ot_msg_t s0 = sample(0, 0u, 0u, 0u);
    s0.session = 0x51u;
    script[n++] = s0;
    for (int k = 0; k < 100; k++) {
        ot_msg_t forged = sample(k + 1, 0u, 0u, 0u);
        forged.session = 0x52u;
        script[n++] = forged;
        if ((k % 4) == 3) {
            script[n++] = msg(OT_MSG_NONE); /* a period passes every fourth message */
        }
    }
    ot_msg_t stop = msg(OT_MSG_STOP);
    stop.session = 0x51u; /* a stop of another session would be refused too */
    script[n++] = stop;
    tp.script = script;
    tp.n_script = n;
    loop.session = 0x51u;
    loop.session_given = 1;
    assert_int_equal(ot_loop_lockstep(&loop), 0);
    assert_true(loop.app.safety.tripped & OT_STATUS_FAULT_LINK);
    assert_int_equal(loop.proto.foreign, 100u);
    assert_int_equal(loop.app.safety.trip_us - loop.app.safety.last_contact_us, 20000u);
}

static void test_faults_latch_until_a_new_configuration(void **state)
{
    (void)state;
    const ot_msg_t cfg = config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE);
    handle(cfg);
    handle(sample(0, 0u, 0u, 0u));
    handle(sample(1, 1000000u, 0u, 0u)); /* a glitch */
    assert_true(FAILSAFE(tp.cmd[1].status) && (tp.cmd[1].status & OT_STATUS_ERR_ENCODER));
    for (int k = 2; k < 8; k++) {
        handle(sample(k, 1000000u, 0u, 0u)); /* plausible steps again */
        assert_true(FAILSAFE(tp.cmd[k].status) && DISARMED(tp.cmd[k].status));
        assert_brake(&tp.cmd[k].bridges);
    }
    handle(cfg); /* a repeat of the configuration is no re-arm */
    handle(sample(8, 1000000u, 0u, 0u));
    assert_true(FAILSAFE(tp.cmd[8].status));
    ot_msg_t again = cfg;
    again.u.config.tag = 2u; /* a new configuration is */
    handle(again);
    handle(sample(0, 1000000u, 0u, 0u));
    handle(sample(1, 1000003u, 0u, 0u));
    assert_false(FAILSAFE(tp.cmd[10].status));
    assert_false(DISARMED(tp.cmd[10].status));
}

static void test_safe_states_coast_brake_and_hold_fallback(void **state)
{
    (void)state;
    static const uint8_t states[] = { OT_SAFE_COAST, OT_SAFE_BRAKE, OT_SAFE_HOLD };
    for (unsigned s = 0; s < 3u; s++) {
        assert_int_equal(setup(NULL), 0);
        set_safety(states[s], 0u, 0);
        handle(config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE));
        handle(sample(0, 0u, 0u, 0u));
        handle(sample(1, 0u, 1u << 24, 0u)); /* a glitch: the encoders are not believed */
        const ot_msg_bridges_t *c = &tp.cmd[1];
        assert_true(FAILSAFE(c->status) && DISARMED(c->status));
        /* Hold needs believed encoders: it falls back to the brake. */
        const uint32_t compare = (states[s] == OT_SAFE_COAST) ? 0u : tp.pwm_period;
        for (int i = 0; i < 3; i++) {
            assert_int_equal(c->bridges.compare[i], compare);
            assert_int_equal(c->bridges.direction[i], 0);
        }
    }
    ot_safety_config_t bad;
    ot_app_safety_defaults(&loop.app, &bad);
    bad.safe_state = 3u;
    assert_int_equal(ot_app_set_safety(&loop.app, &bad), OT_ERR_ARG);
}

/* Configures a circle run starting on the path, at X_d(0). */
static void circle_on_path(void)
{
    ot_traj_t t;
    ot_path_t none;
    ot_path_clear(&none);
    assert_int_equal(ot_traj_init(&t, OT_TRAJ_CIRCLE, (int64_t)OT_CIRCLE_PERIOD_US, 0, &none), OT_OK);
    ot_traj_point_t d;
    assert_int_equal(ot_traj_eval_q20(&t, 0, &d), OT_OK);
    ot_msg_t cfg = config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE);
    cfg.u.config.x0 = d.pose;
    handle(cfg);
}

static void test_a_lost_path_stops_the_robot_and_holds(void **state)
{
    (void)state;
    /* The wheels never turn while the circle runs away: past 1 mm of error the path is lost. */
    for (int hold = 0; hold < 2; hold++) {
        assert_int_equal(setup(NULL), 0);
        set_safety(hold ? OT_SAFE_HOLD : OT_SAFE_BRAKE, 0u, OT_Q20_ONE / 1000);
        circle_on_path();
        int tripped_at = -1;
        tp.wrap = 1;
        for (int k = 0; k < 400 && tripped_at < 0; k++) {
            handle(sample(k, 0u, 0u, 0u));
            if (loop.proto.last_cmd.status & OT_STATUS_FAULT_TRACKING) {
                tripped_at = k;
            }
        }
        assert_true(tripped_at > 0); /* it started on the path, within the bound */
        const ot_msg_telemetry_t *t = &loop.proto.last_tel;
        assert_true(FAILSAFE(t->status));
        if (hold) {
            /* The law runs on, to the pose estimated at the trip, at rest. */
            assert_false(DISARMED(t->status));
            assert_memory_equal(&t->d.pose, &loop.app.safety.hold, sizeof t->d.pose);
            assert_memory_equal(&t->d.pose, &t->x, sizeof t->x); /* the wheels did not move */
            for (int i = 0; i < 3; i++) {
                assert_int_equal(t->d.vel[i], 0);
                assert_int_equal(t->d.acc[i], 0);
            }
            handle(sample(tripped_at + 1, 0u, 0u, 0u)); /* and it keeps holding */
            assert_false(DISARMED(loop.proto.last_cmd.status));
            assert_true(loop.proto.last_cmd.status & OT_STATUS_FAULT_TRACKING);
        } else {
            assert_true(DISARMED(t->status));
            assert_brake(&loop.proto.last_cmd.bridges);
        }
    }
}

static void test_a_stalled_wheel_trips_after_its_time(void **state)
{
    (void)state;
    /* A limit of 1/1000 keeps every wheel saturated against the rose's far start. */
    for (int moving = 0; moving < 2; moving++) {
        assert_int_equal(setup(NULL), 0);
        set_safety(OT_SAFE_BRAKE, 250000u, 0);
        handle(config_msg(OT_TRAJ_ROSE, OT_Q20_ONE / 1000));
        tp.wrap = 1;
        int tripped_at = -1;
        const uint32_t step = moving ? 50u : 0u; /* 50 counts a period: turning, not stalled */
        for (int k = 0; k < 400 && tripped_at < 0; k++) {
            const uint32_t c = (uint32_t)k * step;
            handle(sample(k, c, c, c));
            assert_true((loop.proto.last_cmd.status & (OT_STATUS_SAT_U1 | OT_STATUS_SAT_U2)) != 0u
                        || FAILSAFE(loop.proto.last_cmd.status));
            if (loop.proto.last_cmd.status & OT_STATUS_FAULT_STALL) {
                tripped_at = k;
            }
        }
        if (moving) {
            assert_int_equal(tripped_at, -1);
        } else {
            /* 250 periods of 1 ms at the limit: the 250th sample, index 249, trips. */
            assert_int_equal(tripped_at, 249);
            assert_true(DISARMED(loop.proto.last_cmd.status));
        }
    }
}

static void tick_at(uint64_t t_us, int heartbeat)
{
    static ot_msg_t hb[1];
    hb[0] = msg(OT_MSG_HEARTBEAT);
    tp.script = hb;
    tp.n_script = heartbeat ? 1 : 0;
    tp.next = 0;
    tp.now_us = t_us;
    tp.tick_fn(tp.tick_ctx);
}

static void test_heartbeat_watchdog_on_the_timer_tick(void **state)
{
    (void)state;
    static const uint8_t states[] = { OT_SAFE_BRAKE, OT_SAFE_HOLD };
    for (unsigned s = 0; s < 2u; s++) {
        assert_int_equal(setup(NULL), 0);
        static ot_msg_t cfg[1];
        cfg[0] = config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE);
        tp.script = cfg;
        tp.n_script = 1;
        tp.end_is_none = 1;
        tp.wrap = 1;
        assert_int_equal(ot_loop_timer_init(&loop), OT_OK);
        if (states[s] == OT_SAFE_HOLD) {
            ot_safety_config_t c = loop.app.safety.cfg;
            c.safe_state = OT_SAFE_HOLD;
            assert_int_equal(ot_app_set_safety(&loop.app, &c), OT_OK);
        }
        assert_int_equal(loop.app.safety.cfg.link_timeout_us, 100000u); /* the heartbeat default */
        assert_int_equal(ot_board_tick_start(PERIOD_US, ot_loop_tick, &loop), OT_OK);
        tp.now_us = 0u;
        tp.tick_fn(tp.tick_ctx); /* the configuration arrives: contact */
        /* Heartbeats every 50 ms for 300 ms: no trip. */
        for (uint64_t t = 1000u; t <= 300000u; t += PERIOD_US) {
            tick_at(t, (t % 50000u) == 0u);
            assert_false(FAILSAFE(tp.tel[tp.n_tel - 1].status));
        }
        /* Then silence: the first tick 100 ms after the last heartbeat is in the safe state. */
        uint64_t first = 0u;
        for (uint64_t t = 301000u; (t <= 500000u) && (first == 0u); t += PERIOD_US) {
            tick_at(t, 0);
            if (FAILSAFE(tp.tel[tp.n_tel - 1].status)) {
                first = t;
            }
        }
        assert_int_equal(first, 400000u);
        const uint32_t st = tp.tel[tp.n_tel - 1].status;
        assert_true(st & OT_STATUS_FAULT_LINK);
        if (states[s] == OT_SAFE_HOLD) {
            assert_false(DISARMED(st)); /* the encoders are the board's own: it can hold */
        } else {
            assert_true(DISARMED(st));
            assert_brake(&tp.bridges[tp.n_bridges - 1]);
        }
    }
}

static void test_a_bench_that_never_beats_still_trips(void **state)
{
    (void)state;
    static ot_msg_t cfg[1];
    cfg[0] = config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE);
    tp.script = cfg;
    tp.n_script = 1;
    tp.end_is_none = 1;
    tp.wrap = 1;
    assert_int_equal(ot_loop_timer_init(&loop), OT_OK);
    assert_int_equal(ot_board_tick_start(PERIOD_US, ot_loop_tick, &loop), OT_OK);
    tp.now_us = 7000u;
    tp.tick_fn(tp.tick_ctx);
    for (uint64_t t = 8000u; t < 200000u; t += PERIOD_US) {
        tick_at(t, 0);
    }
    assert_true(loop.app.safety.tripped & OT_STATUS_FAULT_LINK);
    assert_int_equal(loop.app.safety.trip_us, 107000u);
}

static void test_sessions_and_second_senders(void **state)
{
    (void)state;
    /* Pinned by the port: another session is refused and reported on the next reply. */
    ot_proto_set_session(&loop.proto, 0xABCDu);
    ot_msg_t cfg = config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE);
    handle(cfg); /* session 0: not this run's */
    assert_false(loop.app.configured);
    cfg.session = 0xABCDu;
    handle(cfg);
    assert_true(loop.app.configured);
    ot_msg_t s = sample(0, 0u, 0u, 0u);
    s.session = 0xABCEu;
    handle(s);
    assert_int_equal(tp.n_cmd, 0);
    assert_int_equal(loop.proto.foreign, 2u);
    s.session = 0xABCDu;
    handle(s);
    assert_int_equal(tp.n_cmd, 1);
    assert_true(tp.cmd[0].status & OT_STATUS_FOREIGN);
    /* The same step again with other counters: a second sender on the sensor path trips. */
    ot_msg_t other = sample(0, 5u, 0u, 0u);
    other.session = 0xABCDu;
    handle(other);
    assert_true(loop.app.safety.tripped & OT_STATUS_FAULT_CONFLICT);
    ot_msg_t next = sample(1, 5u, 0u, 0u);
    next.session = 0xABCDu;
    handle(next);
    assert_true(FAILSAFE(tp.cmd[tp.n_cmd - 1].status) && DISARMED(tp.cmd[tp.n_cmd - 1].status));

    /* Not pinned (an MCU): the first configuration opens the session. */
    assert_int_equal(setup(NULL), 0);
    cfg.session = 0x77u;
    handle(cfg);
    ot_msg_t s0 = sample(0, 0u, 0u, 0u);
    handle(s0); /* session 0 */
    assert_int_equal(tp.n_cmd, 0);
    s0.session = 0x77u;
    handle(s0);
    assert_int_equal(tp.n_cmd, 1);
}

static void test_a_live_run_keeps_its_configuration_and_path(void **state)
{
    (void)state;
    handle(config_msg(OT_TRAJ_CIRCLE, OT_Q20_ONE));
    handle(sample(0, 0u, 0u, 0u));
    handle(sample(1, 3u, 0u, 0u));
    const ot_traj_t before = loop.app.traj;
    ot_msg_t forged = config_msg(OT_TRAJ_ROSE, 2047 * OT_Q20_ONE);
    handle(forged);
    ot_msg_t begin = msg(OT_MSG_PATH_BEGIN);
    begin.u.path_begin.n_segments = 1;
    handle(begin);
    ot_msg_t seg = msg(OT_MSG_PATH_SEGMENT);
    seg.u.path_segment.duration_us = 1000000;
    handle(seg);
    ot_msg_t end = msg(OT_MSG_PATH_END);
    end.u.path_end.intact = 1u;
    handle(end);
    assert_int_equal(loop.proto.foreign, 2u); /* the configuration and the path's begin */
    assert_int_equal(loop.app.config.trajectory, OT_TRAJ_CIRCLE);
    assert_int_equal(loop.app.config.u_limit, OT_Q20_ONE);
    assert_int_equal(loop.app.path.n, 0u);
    assert_memory_equal(&loop.app.traj, &before, sizeof before);
    handle(sample(2, 6u, 0u, 0u));
    assert_true(tp.cmd[2].status & OT_STATUS_FOREIGN);
    assert_false(DISARMED(tp.cmd[2].status));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_link_watchdog_trips_within_two_periods, setup),
        cmocka_unit_test_setup(test_clock_ticks_drive_a_lock_step_board_and_are_answered, setup),
        cmocka_unit_test_setup(test_heartbeats_do_not_stand_in_for_samples_in_lock_step, setup),
        cmocka_unit_test_setup(test_the_watchdog_counts_board_time_not_messages, setup),
        cmocka_unit_test_setup(test_faults_latch_until_a_new_configuration, setup),
        cmocka_unit_test_setup(test_safe_states_coast_brake_and_hold_fallback, setup),
        cmocka_unit_test_setup(test_a_lost_path_stops_the_robot_and_holds, setup),
        cmocka_unit_test_setup(test_a_stalled_wheel_trips_after_its_time, setup),
        cmocka_unit_test_setup(test_heartbeat_watchdog_on_the_timer_tick, setup),
        cmocka_unit_test_setup(test_a_bench_that_never_beats_still_trips, setup),
        cmocka_unit_test_setup(test_sessions_and_second_senders, setup),
        cmocka_unit_test_setup(test_a_live_run_keeps_its_configuration_and_path, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
