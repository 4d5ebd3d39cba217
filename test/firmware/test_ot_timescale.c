/* test_ot_timescale.c: the path clock of time scaling against the same law in double precision over
 * long runs (open loop on given |u|, and closed on a plant whose |u| grows with s), the chain rule of
 * the scaled feedforward, the identity when nothing saturates, the settings' ranges and hostile times. */
#include <string.h>

#include "ot_test_util.h"
#include "ot_fixed.h"
#include "ot_timescale.h"

#define PERIOD_US 1000u
#define Q30_LSB   (1.0 / 1073741824.0)
#define Q20_LSB   (1.0 / 1048576.0)

/* The law of ot_timescale.h in double, from the settings the instance derived (so the model differs
 * from the firmware only in its arithmetic). */
typedef struct {
    double s, s_prev, s_dot, lag_us, last_us;
    int primed;
    double avail, s_min, fall, rise, gain, period_us;
} model_t;

static void model_init(model_t *m, const ot_timescale_t *ts)
{
    memset(m, 0, sizeof *m);
    m->s = 1.0;
    m->s_prev = 1.0;
    m->avail = t_q20(ts->u_avail);
    m->s_min = t_q30(ts->s_min);
    m->fall = t_q30(ts->fall_step);
    m->rise = t_q30(ts->rise_step);
    m->gain = ldexp(1.0, -(int)ts->lag_shift);
    m->period_us = ts->period_us;
}

static double model_clock(model_t *m, double now_us)
{
    if (!m->primed) {
        m->primed = 1;
        m->last_us = now_us;
        m->s_prev = m->s;
        m->s_dot = 0;
    } else if (now_us > m->last_us) {
        const double dt = now_us - m->last_us;
        m->last_us = now_us;
        m->lag_us += (1.0 - (m->s_prev + m->s) / 2.0) * dt;
        m->s_dot = (m->s - m->s_prev) / (fmax(dt, m->period_us) * 1e-6);
        m->s_prev = m->s;
    }
    return now_us - m->lag_us;
}

static void model_update(model_t *m, double need)
{
    const double target = ((need <= 0.0) || (m->s * m->avail >= need)) ? 1.0 : m->s * m->avail / need;
    const double step = fmin(fmax((target - m->s) * m->gain, -m->fall), m->rise);
    m->s = fmin(fmax(m->s + step, m->s_min), 1.0);
}

/* Any int32, uniformly. */
static int32_t any_i32(uint64_t *rng)
{
    return (int32_t)((int64_t)(t_rand_u64(rng) >> 32) - ((int64_t)1 << 31));
}

static void init_default(ot_timescale_t *ts, q11_20_t limit)
{
    ot_timescale_params_t p;
    ot_timescale_default_params(&p);
    assert_int_equal(ot_timescale_init(ts, &p, limit, PERIOD_US), OT_OK);
}

static void set_u(q11_20_t u[3], double need, uint64_t *rng)
{
    /* the largest |u_i| is need, on a random wheel and sign; the others are smaller */
    const unsigned k = (unsigned)(t_rand_u64(rng) % 3u);
    for (unsigned i = 0; i < 3u; i++) {
        const double mag = (i == k) ? need : need * t_uniform(rng, 0.0, 0.99);
        u[i] = t_to_q20((t_rand_u64(rng) & 1u) ? mag : -mag);
    }
}

/* Settings derived from the designer's units, rounded once. */
static void test_settings_are_the_rounded_rates(void **state)
{
    (void)state;
    ot_timescale_t ts;
    init_default(&ts, OT_Q20_ONE);
    assert_int_equal(ts.u_avail, (q11_20_t)llround(0.9 * 1048576.0));
    assert_int_equal(ts.fall_step, (q1_30_t)llround(2.0 * 1e-3 * 1073741824.0));
    assert_int_equal(ts.rise_step, (q1_30_t)llround(0.5 * 1e-3 * 1073741824.0));
    assert_int_equal(ts.s, OT_Q30_ONE);
    assert_int_equal(ot_timescale_lag_us(&ts), 0);
    uint64_t rng = 5;
    for (int k = 0; k < 1000; k++) {
        const q11_20_t limit = (q11_20_t)(1 + (t_rand_u64(&rng) % ((uint64_t)2047 << 20)));
        init_default(&ts, limit);
        const double want = t_q20(limit) * t_q30(OT_TIMESCALE_HEADROOM_Q30);
        assert_true(fabs(t_q20(ts.u_avail) - fmax(want, Q20_LSB)) <= 0.5 * Q20_LSB);
    }
}

static void test_settings_out_of_range_are_refused(void **state)
{
    (void)state;
    ot_timescale_t ts;
    ot_timescale_params_t p;
    ot_timescale_default_params(&p);
    assert_int_equal(ot_timescale_init(NULL, &p, OT_Q20_ONE, PERIOD_US), OT_ERR_ARG);
    assert_int_equal(ot_timescale_init(&ts, NULL, OT_Q20_ONE, PERIOD_US), OT_ERR_ARG);
    assert_int_equal(ot_timescale_init(&ts, &p, 0, PERIOD_US), OT_ERR_ARG);
    assert_int_equal(ot_timescale_init(&ts, &p, -OT_Q20_ONE, PERIOD_US), OT_ERR_ARG);
    assert_int_equal(ot_timescale_init(&ts, &p, OT_Q20_ONE, 0), OT_ERR_ARG);
    assert_int_equal(ot_timescale_init(&ts, &p, OT_Q20_ONE, (1u << 20) + 1u), OT_ERR_ARG);
    const struct {
        size_t offset;
        int32_t bad;
    } cases[] = {
        { offsetof(ot_timescale_params_t, headroom), 0 },
        { offsetof(ot_timescale_params_t, headroom), OT_Q30_ONE + 1 },
        { offsetof(ot_timescale_params_t, s_min), 0 },
        { offsetof(ot_timescale_params_t, s_min), -5 },
        { offsetof(ot_timescale_params_t, s_min), OT_Q30_ONE + 1 },
        { offsetof(ot_timescale_params_t, fall_per_s), 0 },
        { offsetof(ot_timescale_params_t, fall_per_s), (64 << 20) + 1 },
        { offsetof(ot_timescale_params_t, rise_per_s), -1 },
        { offsetof(ot_timescale_params_t, rise_per_s), (64 << 20) + 1 },
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        ot_timescale_params_t q = p;
        memcpy((char *)&q + cases[k].offset, &cases[k].bad, sizeof(int32_t));
        assert_int_equal(ot_timescale_init(&ts, &q, OT_Q20_ONE, PERIOD_US), OT_ERR_RANGE);
        /* an invalid instance keeps the wall time and changes nothing */
        assert_int_equal(ot_timescale_clock(&ts, 123456), 123456);
        assert_int_equal(ot_timescale_clock(&ts, 999999999), 999999999);
        ot_traj_point_t d = { .pose = { 1, 2, 3 }, .vel = { 4, 5, 6 }, .acc = { 7, 8, 9 } };
        const ot_traj_point_t before = d;
        ot_timescale_scale(&ts, &d);
        assert_memory_equal(&d, &before, sizeof d);
        const q11_20_t u[3] = { INT32_MAX, 0, 0 };
        ot_timescale_update(&ts, u);
        assert_int_equal(ot_timescale_lag_us(&ts), 0);
    }
    p.lag_shift = 17;
    assert_int_equal(ot_timescale_init(&ts, &p, OT_Q20_ONE, PERIOD_US), OT_ERR_RANGE);
    /* null pointers are no-ops, not crashes */
    assert_int_equal(ot_timescale_clock(NULL, 42), 42);
    ot_timescale_scale(NULL, NULL);
    ot_timescale_update(NULL, NULL);
    assert_int_equal(ot_timescale_lag_us(NULL), 0);
}

/* With |u| never above u_avail the clock is the wall clock and the feedforward is the path's own,
 * bit for bit: a run with time scaling that never saturates is the run without it. */
static void test_unsaturated_is_the_identity(void **state)
{
    (void)state;
    ot_timescale_t ts;
    init_default(&ts, OT_Q20_ONE);
    uint64_t rng = 77;
    for (int k = 0; k < 100000; k++) {
        const int64_t now = 5000 + (int64_t)k * PERIOD_US;
        assert_int_equal(ot_timescale_clock(&ts, now), now);
        ot_traj_point_t d;
        d.pose.x = (q11_20_t)(t_rand_u64(&rng) >> 33);
        d.pose.y = (q11_20_t)(t_rand_u64(&rng) >> 33);
        d.pose.th = (q3_28_t)(t_rand_u64(&rng) >> 35);
        for (int i = 0; i < 3; i++) {
            d.vel[i] = any_i32(&rng);
            d.acc[i] = any_i32(&rng);
        }
        const ot_traj_point_t before = d;
        ot_timescale_scale(&ts, &d);
        assert_memory_equal(&d, &before, sizeof d);
        q11_20_t u[3];
        set_u(u, t_uniform(&rng, 0.0, 0.9), &rng);
        ot_timescale_update(&ts, u);
        assert_int_equal(ts.s, OT_Q30_ONE);
    }
    assert_int_equal(ot_timescale_lag_us(&ts), 0);
}

/* The chain rule: vel = s X', acc = s^2 X'' + s_dot X' against double, within one rounding of each
 * product: 0.5 LSB for vel; for acc 0.5 LSB per term and 0.5 LSB of s^2 times |X''| (negligible). */
static void test_scaled_feedforward_is_the_chain_rule(void **state)
{
    (void)state;
    ot_timescale_t ts;
    init_default(&ts, OT_Q20_ONE);
    uint64_t rng = 99;
    for (int k = 0; k < 200000; k++) {
        ts.s = (q1_30_t)(1 + (t_rand_u64(&rng) % (uint64_t)OT_Q30_ONE));
        ts.s_dot = (q11_20_t)t_to_q20(t_uniform(&rng, -64.0, 64.0));
        ot_traj_point_t d;
        memset(&d, 0, sizeof d);
        double x1[3], x2[3];
        for (int i = 0; i < 3; i++) {
            x1[i] = t_uniform(&rng, -8.0, 8.0);
            x2[i] = t_uniform(&rng, -16.0, 16.0);
            d.vel[i] = t_to_q20(x1[i]);
            d.acc[i] = t_to_q20(x2[i]);
        }
        ot_timescale_scale(&ts, &d);
        const double s = t_q30(ts.s);
        for (int i = 0; i < 3; i++) {
            const double v = s * t_q20(t_to_q20(x1[i]));
            const double a = s * s * t_q20(t_to_q20(x2[i])) + t_q20(ts.s_dot) * t_q20(t_to_q20(x1[i]));
            assert_true(fabs(t_q20(d.vel[i]) - v) <= 0.5 * Q20_LSB);
            assert_true(fabs(t_q20(d.acc[i]) - a) <= 1.01 * Q20_LSB);
        }
    }
}

/* One step of the law from the same state, firmware against model, over random states and settings:
 * the update rounds twice (the quotient, 0.5 LSB, and the step away from zero, under 1 LSB), so s is
 * within 1.5 LSB of Q2.30; the clock rounds the lag's increment (0.5 LSB of Q16 us) and s_dot once
 * (0.5 LSB of Q11.20). */
static void test_one_step_matches_the_model(void **state)
{
    (void)state;
    uint64_t rng = 2024;
    double max_ds = 0.0;
    for (int k = 0; k < 1000000; k++) {
        ot_timescale_params_t p;
        ot_timescale_default_params(&p);
        p.headroom = (q1_30_t)(1 + t_rand_u64(&rng) % (uint64_t)OT_Q30_ONE);
        p.s_min = (q1_30_t)(1 + t_rand_u64(&rng) % (uint64_t)(OT_Q30_ONE / 2));
        p.fall_per_s = (q11_20_t)(1 + t_rand_u64(&rng) % ((uint64_t)64 << 20));
        p.rise_per_s = (q11_20_t)(1 + t_rand_u64(&rng) % ((uint64_t)64 << 20));
        p.lag_shift = (uint8_t)(t_rand_u64(&rng) % 17u);
        const uint32_t period = (uint32_t)(100u + t_rand_u64(&rng) % 20000u);
        ot_timescale_t ts;
        assert_int_equal(ot_timescale_init(&ts, &p, t_to_q20(t_uniform(&rng, 0.1, 4.0)), period), OT_OK);
        model_t m;
        model_init(&m, &ts);
        ts.s = (q1_30_t)(p.s_min
                         + (q1_30_t)(t_rand_u64(&rng) % ((uint64_t)OT_Q30_ONE - (uint64_t)p.s_min + 1u)));
        /* the previous rate one update away, as the law leaves it */
        const int64_t back =
            -(int64_t)ts.rise_step
            + (int64_t)(t_rand_u64(&rng) % ((uint64_t)ts.fall_step + (uint64_t)ts.rise_step + 1u));
        const int64_t prev = (int64_t)ts.s + back;
        ts.s_prev = (q1_30_t)((prev < p.s_min) ? p.s_min : ((prev > OT_Q30_ONE) ? OT_Q30_ONE : prev));
        ts.lag_q16 = (int64_t)(t_rand_u64(&rng) >> 24);
        ts.last_us = 1000000;
        ts.primed = 1;
        m.s = t_q30(ts.s);
        m.s_prev = t_q30(ts.s_prev);
        m.lag_us = ts.lag_q16 / 65536.0;
        m.last_us = 1000000.0;
        m.primed = 1;
        const int64_t dt = 1 + (int64_t)(t_rand_u64(&rng) % (3u * period));
        (void)ot_timescale_clock(&ts, 1000000 + dt);
        (void)model_clock(&m, 1000000.0 + (double)dt);
        assert_true(fabs(ts.lag_q16 / 65536.0 - m.lag_us) <= 0.5 / 65536.0 + 1e-9);
        assert_true(fabs(t_q20(ts.s_dot) - m.s_dot) <= 0.5 * Q20_LSB + 1e-12);
        q11_20_t u[3];
        set_u(u, t_uniform(&rng, 0.0, 8.0), &rng);
        const double need = fmax(fmax(fabs(t_q20(u[0])), fabs(t_q20(u[1]))), fabs(t_q20(u[2])));
        ot_timescale_update(&ts, u);
        model_update(&m, need);
        max_ds = fmax(max_ds, fabs(t_q30(ts.s) - m.s));
        assert_true(fabs(t_q30(ts.s) - m.s) <= 1.5 * Q30_LSB);
    }
    print_message("one step: max |s - model| %.2f LSB of Q2.30\n", max_ds / Q30_LSB);
}

/* Closed loop for 10^6 steps on a plant whose |u| is a s + c (a speed term and a friction term), in
 * phases from far beyond the supply to well within it, and one whose demand does not ease with s, with
 * the same 3 % noise for both; each side's |u| comes from its own s, the firmware's rounded to
 * Q11.20. Around the equilibrium a s + c = u_avail the error contracts by 2^-4 (1 - c / u_avail) a
 * step, and the rounding of |u| (0.5 LSB, relative 0.5 2^-20 / u_avail) moves it by 0.5 2^-20 / a:
 * the bound 4 LSB of Q11.20 covers both, and the lag's error is at most that times the time elapsed.
 * The rate settles where the plant needs u_avail and comes back to exactly 1 when it eases. */
static void test_closed_loop_matches_the_model(void **state)
{
    (void)state;
    ot_timescale_t ts;
    init_default(&ts, OT_Q20_ONE);
    model_t m;
    model_init(&m, &ts);
    uint64_t rng = 4242;
    const double avail = t_q20(ts.u_avail);
    double max_ds = 0.0;
    double max_dlag = 0.0;
    double min_s = 1.0;
    int at_one = 0;
    const int steps = 1000000;
    static const double phases[][2] = { { 4.0, 0.05 }, { 1.5, 0.05 }, { 1.0, 0.05 }, { 0.9, 0.0 },
                                        { 0.6, 0.05 }, { 0.0, 3.0 },  { 0.3, 0.0 },  { 1.2, 0.3 } };
    const size_t n_phases = sizeof phases / sizeof phases[0];
    for (int k = 0; k < steps; k++) {
        const double *ph = phases[((size_t)k / 20000u) % n_phases];
        const int64_t now = (int64_t)k * PERIOD_US;
        const int64_t tp = ot_timescale_clock(&ts, now);
        const double tpm = model_clock(&m, (double)now);
        const double noise = t_uniform(&rng, 0.97, 1.03);
        q11_20_t u[3];
        set_u(u, (ph[0] * t_q30(ts.s) + ph[1]) * noise, &rng);
        ot_timescale_update(&ts, u);
        model_update(&m, (ph[0] * m.s + ph[1]) * noise);
        max_ds = fmax(max_ds, fabs(t_q30(ts.s) - m.s));
        max_dlag = fmax(max_dlag, fabs(ts.lag_q16 / 65536.0 - m.lag_us));
        assert_true(fabs((double)tp - tpm) <= 0.5 + max_dlag + 1e-6);
        min_s = fmin(min_s, t_q30(ts.s));
        at_one += (ts.s == OT_Q30_ONE);
        if ((k % 20000) == 19999 && (ph[0] > 0.0) && (ph[0] + ph[1] > avail)) {
            /* the end of a saturating phase: settled where the plant needs u_avail, within the noise */
            const double s_eq = (avail - ph[1]) / ph[0];
            assert_true(fabs(m.s - s_eq) <= 0.05 * s_eq);
        }
    }
    print_message("closed loop, %d steps: max |s - model| %.3g (%.2f LSB Q11.20), lag %.3g us after %.0f s "
                  "(%.1f s behind); min s %.4f, %d steps at s = 1\n",
                  steps, max_ds, max_ds / Q20_LSB, max_dlag, steps * PERIOD_US * 1e-6, m.lag_us * 1e-6, min_s,
                  at_one);
    assert_true(max_ds <= 4.0 * Q20_LSB);
    assert_true(max_dlag <= 4.0 * Q20_LSB * steps * PERIOD_US);
    /* the phases did what they were built for: the clock rested on its floor and came back to 1 */
    assert_true(min_s == t_q30(OT_TIMESCALE_S_MIN_Q30));
    assert_true(at_one > steps / 10);
}

/* The plant of the closed loop, once: a path that eases after 30 s. The rate settles at the
 * equilibrium, the lag is what the slow part cost, and the recovery takes no less than the rise rate
 * allows and no more than a few lag time constants beyond it. */
static void test_recovery_after_the_demand_eases(void **state)
{
    (void)state;
    ot_timescale_t ts;
    init_default(&ts, OT_Q20_ONE);
    const double c = 0.2;
    const double b = 1.1; /* at s = 1, |u| = 1.3: beyond the supply */
    const double avail = t_q20(ts.u_avail);
    const double s_eq = (avail - c) / b;
    int first_at_one = -1;
    for (int k = 0; k < 60000; k++) {
        (void)ot_timescale_clock(&ts, (int64_t)k * PERIOD_US);
        const double demand = (k < 30000) ? 1.0 : 0.5;
        const q11_20_t u[3] = { t_to_q20(-(c + b * demand * t_q30(ts.s))), 0, t_to_q20(0.1) };
        ot_timescale_update(&ts, u);
        if (k == 29999) {
            assert_true(fabs(t_q30(ts.s) - s_eq) <= 4.0 * Q20_LSB);
        }
        if ((k >= 30000) && (first_at_one < 0) && (ts.s == OT_Q30_ONE)) {
            first_at_one = k - 30000;
        }
    }
    const double lag_s = ot_timescale_lag_us(&ts) * 1e-6;
    print_message("recovery: s_eq %.6f, %.3f s behind, back at 1 after %d steps\n", s_eq, lag_s,
                  first_at_one);
    assert_true(lag_s > 0.95 * (1.0 - s_eq) * 30.0);
    assert_true(lag_s < (1.0 - s_eq) * 30.0 + 1.0);
    const double rise_steps = (1.0 - s_eq) / t_q30(ts.rise_step);
    assert_true(first_at_one >= (int)floor(rise_steps));
    assert_true(first_at_one <= (int)rise_steps + 16 * 40);
    assert_int_equal(ts.s, OT_Q30_ONE);
}

/* Times and inputs a hostile link could deliver: backwards, repeated, huge jumps, the ends of int64,
 * |u| on the rails. Nothing overflows (UBSan), s stays in [s_min, 1], the lag never decreases and
 * the path never runs ahead of the wall clock. */
static void test_hostile_times_and_inputs(void **state)
{
    (void)state;
    ot_timescale_t ts;
    init_default(&ts, OT_Q20_ONE);
    uint64_t rng = 31337;
    int64_t now = 0;
    int64_t last_lag = 0;
    for (int k = 0; k < 200000; k++) {
        const uint64_t r = t_rand_u64(&rng);
        switch (r % 8u) {
        case 0:
            now = (int64_t)(t_rand_u64(&rng) >> 1) - (int64_t)(t_rand_u64(&rng) >> 1);
            break;
        case 1:
            now = (r & 16u) ? INT64_MAX : INT64_MIN;
            break;
        case 2:
            break; /* the same time again */
        case 3:
            now = (now > INT64_MIN + 1000) ? now - 1000 : now;
            break;
        default:
            now = (now < INT64_MAX - 1000) ? now + 1000 : now;
            break;
        }
        const int64_t tp = ot_timescale_clock(&ts, now);
        assert_true(tp <= now);
        const int64_t lag = ot_timescale_lag_us(&ts);
        assert_true(lag >= last_lag);
        assert_true(lag <= ((int64_t)1 << 46));
        last_lag = lag;
        q11_20_t u[3];
        for (int i = 0; i < 3; i++) {
            const uint64_t pick = t_rand_u64(&rng);
            u[i] = (pick % 4u == 0u) ? INT32_MIN : ((pick % 4u == 1u) ? INT32_MAX : any_i32(&rng));
        }
        ot_timescale_update(&ts, u);
        assert_true((ts.s >= ts.s_min) && (ts.s <= OT_Q30_ONE));
        ot_traj_point_t d;
        for (int i = 0; i < 3; i++) {
            d.vel[i] = any_i32(&rng);
            d.acc[i] = any_i32(&rng);
        }
        ot_timescale_scale(&ts, &d);
    }
    /* a clock that has lagged long enough saturates instead of wrapping */
    ts.lag_q16 = ((int64_t)1 << 62) - 5;
    ts.s = ts.s_min;
    ts.s_prev = ts.s_min;
    ts.last_us = 0;
    assert_int_equal(ot_timescale_clock(&ts, (int64_t)1 << 40), ((int64_t)1 << 40) - ((int64_t)1 << 46));
    assert_int_equal(ts.lag_q16, (int64_t)1 << 62);
    assert_int_equal(ot_timescale_clock(&ts, INT64_MIN + 5), INT64_MIN);
}

/* A skipped sample: the lag covers the whole gap, and s_dot is the change over it. */
static void test_lost_sample_spans_the_gap(void **state)
{
    (void)state;
    ot_timescale_t ts;
    init_default(&ts, OT_Q20_ONE);
    (void)ot_timescale_clock(&ts, 0);
    ts.s = OT_Q30_ONE / 2;
    (void)ot_timescale_clock(&ts, 3 * PERIOD_US);
    /* s linear from 1 to 1/2 over 3 ms: the path clock fell behind by 3 ms * (1 - 3/4) */
    assert_int_equal(ot_timescale_lag_us(&ts), 750);
    assert_true(fabs(t_q20(ts.s_dot) - (-0.5 / 3e-3)) <= 0.5 * Q20_LSB);
    /* a shorter interval than the period does not steepen s_dot */
    ts.s = OT_Q30_ONE / 4;
    (void)ot_timescale_clock(&ts, 3 * PERIOD_US + 10);
    assert_true(fabs(t_q20(ts.s_dot) - (-0.25 / 1e-3)) <= 0.5 * Q20_LSB);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_settings_are_the_rounded_rates),
        cmocka_unit_test(test_settings_out_of_range_are_refused),
        cmocka_unit_test(test_unsaturated_is_the_identity),
        cmocka_unit_test(test_scaled_feedforward_is_the_chain_rule),
        cmocka_unit_test(test_one_step_matches_the_model),
        cmocka_unit_test(test_closed_loop_matches_the_model),
        cmocka_unit_test(test_recovery_after_the_demand_eases),
        cmocka_unit_test(test_hostile_times_and_inputs),
        cmocka_unit_test(test_lost_sample_spans_the_gap),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
