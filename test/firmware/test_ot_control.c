/* test_ot_control.c: the control step against the law of docs/interfaces.md evaluated in double
 * from the same constants, the saturation corners of the duty, and
 * the error paths that disarm the bridges. */
#include <string.h>

#include "ot_test_util.h"
#include "ot_control.h"

/* U and U_H in double, from the constants of g (docs/interfaces.md). */
static void reference(const ot_gains_t *g, const double x[3], const double v[3], const double xd[3],
                      const double vd[3], const double ad[3], int robust, double u[3], double uh[3])
{
    double chi[6];
    for (int i = 0; i < 3; i++) {
        chi[i] = xd[i] - x[i];
        chi[3 + i] = vd[i] - v[i];
    }
    chi[2] = t_wrap(chi[2]);
    double a[3];
    double h[3] = { 0, 0, 0 };
    for (int i = 0; i < 3; i++) {
        a[i] = ad[i] + t_frac(g->kd[i], g->kd_frac) * chi[3 + i] + t_frac(g->kp[i], g->kp_frac) * chi[i];
        for (int j = 0; robust && (j < 6); j++) {
            h[i] += t_frac(g->kh[i][j], g->kh_frac) * chi[j];
        }
    }
    const double c = cos(x[2]);
    const double s = sin(x[2]);
    const double ab[3] = { c * a[0] + s * a[1], -s * a[0] + c * a[1], a[2] };
    const double hb[3] = { c * h[0] + s * h[1], -s * h[0] + c * h[1], h[2] };
    const double vb[3] = { c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2] };
    for (int i = 0; i < 3; i++) {
        uh[i] = 0;
        u[i] = t_frac(g->m2w[i], g->m2w_frac) * v[2] * v[2];
        for (int j = 0; j < 3; j++) {
            uh[i] += t_frac(g->m1[i][j], g->m1_frac) * hb[j];
            u[i] += t_frac(g->m1[i][j], g->m1_frac) * ab[j] + t_frac(g->m2v[i][j], g->m2v_frac) * vb[j];
        }
        u[i] += uh[i];
    }
}

static void set_input(ot_control_in_q20_t *in, const double x[3], const double v[3], const double xd[3],
                      const double vd[3], const double ad[3])
{
    in->x.x = t_to_q20(x[0]);
    in->x.y = t_to_q20(x[1]);
    in->x.th = t_to_q28(t_wrap(x[2]));
    in->d.pose.x = t_to_q20(xd[0]);
    in->d.pose.y = t_to_q20(xd[1]);
    in->d.pose.th = t_to_q28(t_wrap(xd[2]));
    for (int i = 0; i < 3; i++) {
        in->v[i] = t_to_q20(v[i]);
        in->d.vel[i] = t_to_q20(vd[i]);
        in->d.acc[i] = t_to_q20(ad[i]);
    }
}

static void test_matches_double_law(void **state)
{
    (void)state;
    ot_control_q20_t c;
    assert_int_equal(ot_control_init_q20(&c, &ot_gains_compiled), OT_OK);
    uint64_t s = 21;
    double worst = 0.0;
    for (int k = 0; k < 20001; k++) {
        double x[3] = { t_uniform(&s, -10, 10), t_uniform(&s, -10, 10), t_uniform(&s, -T_PI, T_PI) };
        double v[3] = { t_uniform(&s, -2, 2), t_uniform(&s, -2, 2), t_uniform(&s, -3, 3) };
        double xd[3] = { x[0] + t_uniform(&s, -1, 1), x[1] + t_uniform(&s, -1, 1),
                         x[2] + t_uniform(&s, -T_PI, T_PI) };
        double vd[3] = { v[0] + t_uniform(&s, -2, 2), v[1] + t_uniform(&s, -2, 2),
                         v[2] + t_uniform(&s, -2, 2) };
        double ad[3] = { t_uniform(&s, -3, 3), t_uniform(&s, -3, 3), t_uniform(&s, -6, 6) };
        const int robust = k & 1;
        ot_control_in_q20_t in;
        set_input(&in, x, v, xd, vd, ad);
        /* The reference sees exactly the quantised inputs. */
        x[0] = t_q20(in.x.x);
        x[1] = t_q20(in.x.y);
        x[2] = t_q28(in.x.th);
        xd[0] = t_q20(in.d.pose.x);
        xd[1] = t_q20(in.d.pose.y);
        xd[2] = t_q28(in.d.pose.th);
        for (int i = 0; i < 3; i++) {
            v[i] = t_q20(in.v[i]);
            vd[i] = t_q20(in.d.vel[i]);
            ad[i] = t_q20(in.d.acc[i]);
        }
        ot_control_set_robust_q20(&c, robust);
        ot_control_out_q20_t out;
        assert_int_equal(ot_control_step_q20(&c, &in, &out), OT_OK);
        double u[3];
        double uh[3];
        reference(&ot_gains_compiled, x, v, xd, vd, ad, robust, u, uh);
        for (int i = 0; i < 3; i++) {
            worst = fmax(worst, fabs(t_q20(out.u[i]) - u[i]));
            assert_true(fabs(t_q20(out.u_h[i]) - uh[i]) <= 8.0 / 1048576.0);
        }
        assert_int_equal((out.status & OT_STATUS_ROBUST) != 0, robust);
    }
    print_message("control step: worst |du| %.2f LSB of Q11.20\n", worst * 1048576.0);
    assert_true(worst <= 16.0 / 1048576.0);
}

/* Gains that make U = Xdd_d exactly at theta = 0: M1 = I, every other constant 0. */
static const int32_t I3[3][3] = { { 1 << 30, 0, 0 }, { 0, 1 << 30, 0 }, { 0, 0, 1 << 30 } };
static const int32_t Z3[3][3] = { { 0 } };
static const int32_t Z36[3][6] = { { 0 } };
static const int32_t Z[3] = { 0, 0, 0 };
static const int32_t ONE_COUNT = 1 << 20;

static ot_gains_t pass_through(void)
{
    ot_gains_t g = ot_gains_compiled;
    g.kp = Z;
    g.kd = Z;
    g.kh = Z36;
    g.m1 = I3;
    g.m2v = Z3;
    g.m2w = Z;
    g.kin = I3;
    g.kin_inv = I3;
    g.wheel_m_per_count = &ONE_COUNT;
    g.kp_frac = g.kd_frac = g.kh_frac = g.m2v_frac = g.m2w_frac = 20;
    g.m1_frac = g.kin_frac = g.kin_inv_frac = 30;
    g.wheel_frac = 20;
    return g;
}

static ot_control_out_q20_t step_acc(const ot_control_q20_t *c, q11_20_t a0, q11_20_t a1, q11_20_t a2,
                                     ot_err_t want)
{
    ot_control_in_q20_t in;
    memset(&in, 0, sizeof in);
    in.d.acc[0] = a0;
    in.d.acc[1] = a1;
    in.d.acc[2] = a2;
    ot_control_out_q20_t out;
    assert_int_equal(ot_control_step_q20(c, &in, &out), want);
    return out;
}

static void test_saturation_corners(void **state)
{
    (void)state;
    const ot_gains_t g = pass_through();
    ot_control_q20_t c;
    assert_int_equal(ot_control_init_q20(&c, &g), OT_OK);
    const q11_20_t one = OT_Q20_ONE;
    /* Exactly at the limit: not saturated. One LSB beyond: clipped and flagged. */
    ot_control_out_q20_t o = step_acc(&c, one, -one, 0, OT_OK);
    assert_int_equal(o.duty[0], one);
    assert_int_equal(o.duty[1], -one);
    assert_int_equal(o.status & (OT_STATUS_SAT_U1 | OT_STATUS_SAT_U2 | OT_STATUS_SAT_U3), 0);
    o = step_acc(&c, one + 1, -one - 1, t_to_q20(0.5), OT_OK);
    assert_int_equal(o.u[0], one + 1); /* u stays unsaturated */
    assert_int_equal(o.duty[0], one);
    assert_int_equal(o.duty[1], -one);
    assert_int_equal(o.duty[2], t_to_q20(0.5));
    assert_int_equal(o.status & 7u, OT_STATUS_SAT_U1 | OT_STATUS_SAT_U2);
    assert_int_equal(o.status & OT_STATUS_ERR_MASK, 0);
    /* Far beyond, in every wheel. */
    o = step_acc(&c, t_to_q20(1000.0), t_to_q20(-1000.0), t_to_q20(1.5), OT_OK);
    assert_int_equal(o.status & 7u, 7u);
    assert_int_equal(o.duty[2], one);
}

static void test_lifted_limit(void **state)
{
    (void)state;
    const ot_gains_t g = pass_through();
    ot_control_q20_t c;
    assert_int_equal(ot_control_init_q20(&c, &g), OT_OK);
    assert_int_equal(ot_control_set_limit_q20(&c, 0), OT_ERR_ARG);
    assert_int_equal(ot_control_set_limit_q20(&c, -5), OT_ERR_ARG);
    assert_int_equal(ot_control_set_limit_q20(&c, INT32_MAX), OT_ERR_ARG);
    assert_int_equal(ot_control_set_limit_q20(&c, t_to_q20(3.0)), OT_OK);
    ot_control_out_q20_t o = step_acc(&c, t_to_q20(2.5), t_to_q20(-3.5), t_to_q20(0.25), OT_OK);
    assert_int_equal(o.duty[0], t_to_q20(2.5)); /* above 1 only because the bench asked */
    assert_int_equal(o.duty[1], t_to_q20(-3.0));
    assert_int_equal(o.status & 7u, OT_STATUS_SAT_U2);
    ot_control_reset_q20(&c);
    o = step_acc(&c, t_to_q20(2.5), 0, 0, OT_OK);
    assert_int_equal(o.duty[0], OT_Q20_ONE);
}

static void test_overflow_disarms(void **state)
{
    (void)state;
    const ot_gains_t g = pass_through();
    ot_control_q20_t c;
    assert_int_equal(ot_control_init_q20(&c, &g), OT_OK);
    ot_control_out_q20_t o = step_acc(&c, INT32_MAX, 0, 0, OT_ERR_OVERFLOW);
    assert_true(o.status & OT_STATUS_ERR_OVERFLOW);
    assert_true(o.status & OT_STATUS_DISARMED);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(o.duty[i], 0);
    }
    /* An overflow inside the products, not at the input: a huge M1. */
    ot_gains_t big = g;
    static const int32_t HUGE3[3][3] = { { 1 << 30, 0, 0 }, { 0, 1 << 30, 0 }, { 0, 0, 1 << 30 } };
    big.m1 = HUGE3;
    big.m1_frac = 8; /* 4.2e6 per m/s^2 */
    assert_int_equal(ot_control_init_q20(&c, &big), OT_OK);
    o = step_acc(&c, t_to_q20(1.0), 0, 0, OT_ERR_OVERFLOW);
    assert_true(o.status & OT_STATUS_DISARMED);
    o = step_acc(&c, 0, 0, 0, OT_OK); /* and recovers when the input is sane */
    assert_int_equal(o.status & OT_STATUS_DISARMED, 0);
}

static void test_baseline_has_no_u_h(void **state)
{
    (void)state;
    ot_control_q20_t c;
    assert_int_equal(ot_control_init_q20(&c, &ot_gains_compiled), OT_OK);
    ot_control_in_q20_t in;
    const double x[3] = { 1, 2, 0.3 }, v[3] = { 0.1, -0.2, 0.5 }, xd[3] = { 1.4, 1.7, -0.2 },
                 vd[3] = { 0.3, 0.2, 0.1 }, ad[3] = { 0.5, -0.5, 1.0 };
    set_input(&in, x, v, xd, vd, ad);
    ot_control_out_q20_t rob;
    ot_control_out_q20_t base;
    assert_int_equal(ot_control_step_q20(&c, &in, &rob), OT_OK);
    ot_control_set_robust_q20(&c, 0);
    assert_int_equal(ot_control_step_q20(&c, &in, &base), OT_OK);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(base.u_h[i], 0);
        assert_true(abs(rob.u[i] - rob.u_h[i] - base.u[i]) <= 2);
    }
    assert_true(abs(rob.u_h[0]) > 1000);
    assert_int_equal(base.status & OT_STATUS_ROBUST, 0);
}

static void test_errors(void **state)
{
    (void)state;
    ot_control_q20_t c;
    ot_control_out_q20_t o;
    ot_control_in_q20_t in;
    memset(&in, 0, sizeof in);
    assert_int_equal(ot_control_init_q20(NULL, &ot_gains_compiled), OT_ERR_ARG);
    assert_int_equal(ot_control_init_q20(&c, NULL), OT_ERR_ARG);
    assert_int_equal(ot_control_step_q20(&c, &in, &o), OT_ERR_STATE); /* failed init left it unbound */
    assert_true(o.status & OT_STATUS_ERR_STATE);
    assert_true(o.status & OT_STATUS_DISARMED);
    assert_int_equal(ot_control_step_q20(NULL, &in, &o), OT_ERR_ARG);
    assert_int_equal(ot_control_step_q20(&c, NULL, &o), OT_ERR_ARG);
    assert_int_equal(ot_control_step_q20(&c, &in, NULL), OT_ERR_ARG);
    /* Constants outside the contract are refused at init. */
    ot_gains_t g = ot_gains_compiled;
    static const int32_t TOO_BIG[3] = { (1 << 30) + 1, 0, 0 };
    g.kp = TOO_BIG;
    assert_int_equal(ot_control_init_q20(&c, &g), OT_ERR_RANGE);
    g = ot_gains_compiled;
    g.m1_frac = 7;
    assert_int_equal(ot_control_init_q20(&c, &g), OT_ERR_RANGE);
    g = ot_gains_compiled;
    g.kh_frac = 47;
    assert_int_equal(ot_control_init_q20(&c, &g), OT_ERR_RANGE);
    g = ot_gains_compiled;
    g.control_period_us = 0;
    assert_int_equal(ot_control_init_q20(&c, &g), OT_ERR_RANGE);
    assert_int_equal(ot_gains_check(&ot_gains_compiled), OT_OK);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_matches_double_law),  cmocka_unit_test(test_saturation_corners),
        cmocka_unit_test(test_lifted_limit),        cmocka_unit_test(test_overflow_disarms),
        cmocka_unit_test(test_baseline_has_no_u_h), cmocka_unit_test(test_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
