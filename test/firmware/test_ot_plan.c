/* test_ot_plan.c: a timing plan: its table against linear interpolation in double precision, its ranges
 * and CRC (against zlib's), the path clock following it (alone, and capped by reactive scaling), and
 * the protocol's upload rules: whole, in order, of the right CRC, and only while no run is live. */
#include <math.h>
#include <string.h>

#include "ot_test_util.h"
#include "ot_loop.h"
#include "ot_plan.h"
#include "ot_test_loop.h"
#include "ot_test_port.h"
#include "ot_timescale.h"

static ot_plan_t plan;

static void fill(uint32_t knot_us, uint32_t n)
{
    ot_plan_clear(&plan);
    plan.knot_us = knot_us;
    plan.n = n;
    for (uint32_t k = 0; k < n; k++) {
        plan.rate[k] = (uint16_t)((k * 7919u) % (OT_PLAN_RATE_ONE + 1u)); /* any rates in range */
    }
}

static double model_rate(int64_t t_us)
{
    if (t_us <= 0) {
        return plan.rate[0] / 16384.0;
    }
    const double k = (double)t_us / plan.knot_us;
    if (k >= plan.n - 1u) {
        return plan.rate[plan.n - 1u] / 16384.0;
    }
    const uint32_t i = (uint32_t)floor(k);
    const double f = k - i;
    return (plan.rate[i] * (1.0 - f) + plan.rate[i + 1u] * f) / 16384.0;
}

static void test_the_rate_is_the_linear_interpolation_of_the_knots(void **state)
{
    (void)state;
    fill(136591u, OT_PLAN_MAX_KNOTS);
    const int64_t times[] = { INT64_MIN,
                              -1,
                              0,
                              1,
                              68295,
                              136591,
                              136592,
                              5000000,
                              139740000,
                              (int64_t)136591 * 1023,
                              (int64_t)136591 * 1023 + 1,
                              INT64_MAX };
    for (unsigned i = 0; i < sizeof times / sizeof times[0]; i++) {
        const double got = ot_plan_rate_q30(&plan, times[i]) / 1073741824.0;
        assert_true(fabs(got - model_rate(times[i])) <= 0.5 / 16384.0 + 1e-12);
    }
    for (int64_t t = 0; t < (int64_t)136591 * 1030; t += 99991) {
        const double got = ot_plan_rate_q30(&plan, t) / 1073741824.0;
        assert_true(fabs(got - model_rate(t)) <= 0.5 / 16384.0 + 1e-12);
    }
    ot_plan_clear(&plan);
    assert_int_equal(ot_plan_rate_q30(&plan, 12345), OT_Q30_ONE); /* no plan: the nominal rate */
}

static void test_a_plan_outside_its_ranges_is_refused(void **state)
{
    (void)state;
    fill(1000u, 2u);
    assert_int_equal(ot_plan_check(&plan), OT_OK);
    plan.rate[1] = (uint16_t)(OT_PLAN_RATE_ONE + 1u); /* faster than the nominal path */
    assert_int_equal(ot_plan_check(&plan), OT_ERR_RANGE);
    fill(999u, 2u);
    assert_int_equal(ot_plan_check(&plan), OT_ERR_RANGE);
    fill((uint32_t)OT_PLAN_MAX_KNOT_US + 1u, 2u);
    assert_int_equal(ot_plan_check(&plan), OT_ERR_RANGE);
    fill(1000u, 1u);
    assert_int_equal(ot_plan_check(&plan), OT_ERR_RANGE);
    fill(1000u, OT_PLAN_MAX_KNOTS);
    plan.n = OT_PLAN_MAX_KNOTS + 1u;
    assert_int_equal(ot_plan_check(&plan), OT_ERR_RANGE);
    assert_int_equal(ot_plan_check(NULL), OT_ERR_ARG);
}

static void test_the_crc_is_zlib_s(void **state)
{
    (void)state;
    ot_plan_clear(&plan);
    plan.n = 4u;
    plan.rate[0] = 0u;
    plan.rate[1] = 16384u;
    plan.rate[2] = 8192u;
    plan.rate[3] = 12345u;
    assert_int_equal(ot_plan_crc32(&plan), 0x2dc17cd6u); /* zlib.crc32 of the little-endian words */
}

static void test_the_clock_follows_the_plan_and_reactive_scaling_only_slows_it(void **state)
{
    (void)state;
    ot_timescale_params_t p;
    ot_timescale_default_params(&p);
    ot_timescale_t ts;
    assert_int_equal(ot_timescale_init(&ts, &p, OT_Q20_ONE, 1000u), OT_OK);
    ot_timescale_start(&ts, 0); /* a plan from rest: the clock still moves */
    assert_int_equal(ts.s, ts.s_min);
    ot_timescale_follow(&ts, OT_Q30_ONE / 2, 0);
    assert_int_equal(ts.s, OT_Q30_ONE / 2);
    ot_timescale_follow(&ts, OT_Q30_ONE / 4, 1); /* capped: slower */
    assert_int_equal(ts.s, OT_Q30_ONE / 4);
    ot_timescale_follow(&ts, OT_Q30_ONE, 1); /* a faster plan does not speed up the reactive rate */
    assert_int_equal(ts.s, OT_Q30_ONE / 4);
    ot_timescale_follow(&ts, OT_Q30_ONE, 0);
    assert_int_equal(ts.s, OT_Q30_ONE);
}

/* The protocol's rules, on a configured, disarmed board. */
static ot_loop_t loop;

static int setup(void **state)
{
    (void)state;
    return tl_init(&loop);
}

static void handle(ot_msg_t m)
{
    m.session = 7u;
    assert_int_equal(ot_proto_handle(&loop.proto, &m), OT_PROTO_CONTINUE);
}

static void upload(uint32_t knot_us, uint32_t n, const uint16_t *rates, uint32_t crc, int skip_chunk)
{
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = OT_MSG_PLAN_BEGIN;
    m.u.plan_begin.n_knots = (int32_t)n;
    m.u.plan_begin.knot_us = knot_us;
    handle(m);
    for (uint32_t k = 0; k < n; k += OT_PLAN_CHUNK_RATES) {
        memset(&m, 0, sizeof m);
        m.kind = OT_MSG_PLAN_CHUNK;
        m.u.plan_chunk.index = (int32_t)k;
        m.u.plan_chunk.count = (n - k < OT_PLAN_CHUNK_RATES) ? n - k : OT_PLAN_CHUNK_RATES;
        for (uint32_t j = 0; j < m.u.plan_chunk.count; j++) {
            m.u.plan_chunk.rate[j] = rates[k + j];
        }
        if (!(skip_chunk && (k == OT_PLAN_CHUNK_RATES))) {
            handle(m);
        }
    }
    memset(&m, 0, sizeof m);
    m.kind = OT_MSG_PLAN_END;
    m.u.plan_end.intact = 1u;
    m.u.plan_end.crc32 = crc;
    handle(m);
}

static uint32_t crc_of(const uint16_t *rates, uint32_t n)
{
    ot_plan_clear(&plan);
    plan.n = n;
    memcpy(plan.rate, rates, n * sizeof rates[0]);
    return ot_plan_crc32(&plan);
}

static void test_a_whole_plan_is_taken_and_a_damaged_one_refuses_the_run(void **state)
{
    (void)state;
    uint16_t rates[20];
    for (unsigned k = 0; k < 20u; k++) {
        rates[k] = (uint16_t)(8192u + k);
    }
    const uint32_t crc = crc_of(rates, 20u);
    upload(50000u, 20u, rates, crc, 0);
    assert_int_equal(loop.app.plan.n, 20u);
    assert_int_equal(loop.app.plan.rate[19], 8211u);
    assert_false(loop.app.plan_refused);
    upload(50000u, 20u, rates, crc ^ 1u, 0); /* a bad CRC */
    assert_int_equal(loop.app.plan.n, 0u);
    assert_true(loop.app.plan_refused);
    upload(50000u, 20u, rates, crc, 1); /* a chunk lost */
    assert_true(loop.app.plan_refused);
    rates[3] = (uint16_t)(OT_PLAN_RATE_ONE + 1u); /* a rate out of range */
    upload(50000u, 20u, rates, crc_of(rates, 20u), 0);
    assert_true(loop.app.plan_refused);
    rates[3] = 0u;
    upload(50000u, 20u, rates, crc_of(rates, 20u), 0);
    assert_false(loop.app.plan_refused);
    assert_int_equal(loop.app.plan.rate[3], 0u);
}

static void test_a_plan_is_not_replaced_while_the_run_is_live(void **state)
{
    (void)state;
    uint16_t rates[2] = { 16384u, 16384u };
    upload(1000000u, 2u, rates, crc_of(rates, 2u), 0);
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = OT_MSG_CONFIG;
    m.u.config.robust = 1;
    m.u.config.trajectory = OT_TRAJ_CIRCLE;
    m.u.config.t0_us = 150000000;
    m.u.config.u_limit = OT_Q20_ONE;
    m.u.config.steps = 1000;
    handle(m);
    for (int32_t k = 0; k < 2; k++) {
        memset(&m, 0, sizeof m);
        m.kind = OT_MSG_SAMPLE;
        m.u.sample.seq = k;
        m.u.sample.utime_us = (int64_t)k * 1000;
        handle(m);
    }
    assert_false(tp.cmd[1].status & OT_STATUS_DISARMED); /* live */
    const uint32_t foreign = loop.proto.foreign;
    uint16_t slow[2] = { 100u, 100u };
    upload(1000000u, 2u, slow, crc_of(slow, 2u), 0);
    assert_int_equal(loop.app.plan.rate[0], 16384u); /* kept */
    assert_true(loop.proto.foreign > foreign);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_the_rate_is_the_linear_interpolation_of_the_knots),
        cmocka_unit_test(test_a_plan_outside_its_ranges_is_refused),
        cmocka_unit_test(test_the_crc_is_zlib_s),
        cmocka_unit_test(test_the_clock_follows_the_plan_and_reactive_scaling_only_slows_it),
        cmocka_unit_test_setup(test_a_whole_plan_is_taken_and_a_damaged_one_refuses_the_run, setup),
        cmocka_unit_test_setup(test_a_plan_is_not_replaced_while_the_run_is_live, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
