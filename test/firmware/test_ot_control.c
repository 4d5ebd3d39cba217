/* test_ot_control.c: the control step against the law of docs/interfaces.md evaluated in double
 * from the same constants, the saturation corners of the duty, the error paths that disarm the
 * bridges, and the step against the composition of primitives it replaced, bit for bit. */
#include <string.h>

#include "ot_test_util.h"
#include "ot_control.h"
#include "ot_fixed.h"
#include "ot_kinematics.h"
#include "ot_trig.h"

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

/* The step as it was written before it was fused: the same roundings through the library's
 * vector primitives (each tested against its own former formula). */
static int ref_any_rail(const int32_t *v, unsigned n)
{
    int r = 0;
    for (unsigned i = 0; i < n; i++) {
        r |= ot_at_rail_i32(v[i]);
    }
    return r;
}

static ot_err_t ref_step(const ot_control_q20_t *c, const ot_control_in_q20_t *in, ot_control_out_q20_t *out)
{
    out->status = 0;
    for (unsigned i = 0; i < 3u; i++) {
        out->e[i] = 0;
        out->u[i] = 0;
        out->u_h[i] = 0;
    }
    const ot_gains_t *g = c->g;
    q11_20_t chi[6];
    chi[0] = ot_sub_sat_i32(in->d.pose.x, in->x.x);
    chi[1] = ot_sub_sat_i32(in->d.pose.y, in->x.y);
    const q3_28_t eth = ot_turn_to_rad_q28(ot_rad_to_turn_i32(in->d.pose.th, OT_Q28_FRAC)
                                           - ot_rad_to_turn_i32(in->x.th, OT_Q28_FRAC));
    chi[2] = (q11_20_t)ot_rshift_round_i64(eth, 8u);
    for (unsigned i = 0; i < 3u; i++) {
        chi[3u + i] = ot_sub_sat_i32(in->d.vel[i], in->v[i]);
    }
    q11_20_t kd_edot[3];
    q11_20_t kp_e[3];
    q11_20_t a[3];
    ot_diag3_vec_i32(g->kd, g->kd_frac, &chi[3], kd_edot);
    ot_diag3_vec_i32(g->kp, g->kp_frac, &chi[0], kp_e);
    ot_vec3_add_sat_i32(in->d.acc, kd_edot, a);
    ot_vec3_add_sat_i32(a, kp_e, a);
    q1_30_t s;
    q1_30_t co;
    ot_sincos_q30(in->x.th, &s, &co);
    q11_20_t body[3];
    q11_20_t u0[3];
    q11_20_t m2[3];
    ot_rotz_vec3_i32(-s, co, a, body);
    ot_mat3_vec_i32(g->m1, g->m1_frac, body, u0);
    ot_rotz_vec3_i32(-s, co, in->v, body);
    ot_mat3_vec_i32(g->m2v, g->m2v_frac, body, m2);
    ot_vec3_add_sat_i32(u0, m2, u0);
    const q11_20_t w2 = ot_mul_q20(in->v[2], in->v[2]);
    for (unsigned i = 0; i < 3u; i++) {
        u0[i] = ot_add_sat_i32(u0[i], ot_mul_sat_i32(g->m2w[i], w2, g->m2w_frac));
    }
    q11_20_t h[3] = { 0, 0, 0 };
    if (c->robust) {
        ot_mat36_vec_i32(g->kh, g->kh_frac, chi, h);
        ot_rotz_vec3_i32(-s, co, h, body);
        ot_mat3_vec_i32(g->m1, g->m1_frac, body, out->u_h);
        out->status |= OT_STATUS_ROBUST;
    }
    ot_vec3_add_sat_i32(u0, out->u_h, out->u);
    out->e[0] = chi[0];
    out->e[1] = chi[1];
    out->e[2] = chi[2];
    if (ref_any_rail(chi, 6u) || ref_any_rail(a, 3u) || ref_any_rail(u0, 3u) || ref_any_rail(h, 3u)
        || ref_any_rail(out->u_h, 3u) || ref_any_rail(out->u, 3u) || ref_any_rail(&w2, 1u)) {
        ot_control_disarm_q20(out, OT_STATUS_ERR_OVERFLOW);
        return OT_ERR_OVERFLOW;
    }
    const q11_20_t lim = c->u_limit;
    for (unsigned i = 0; i < 3u; i++) {
        q11_20_t d = out->u[i];
        if (d > lim) {
            d = lim;
            out->status |= OT_STATUS_SAT_U1 << i;
        } else if (d < -lim) {
            d = -lim;
            out->status |= OT_STATUS_SAT_U1 << i;
        }
        out->duty[i] = d;
    }
    return OT_OK;
}

/* An int32 of a random width and sign, an extreme now and then. */
static int32_t rand_width(uint64_t *rng)
{
    const uint64_t r = t_rand_u64(rng);
    switch (r % 16u) {
    case 0:
        return INT32_MAX;
    case 1:
        return INT32_MIN;
    case 2:
        return INT32_MIN + 1;
    default:
        return ot_asr_i32(ot_i32_of_bits((uint32_t)(r >> 32)), (unsigned)((r >> 8) % 32u));
    }
}

/* Random constants within the contract (|c| <= 2^30), an eighth of them zero. */
static void fill_gain(int32_t *v, unsigned n, uint64_t *rng)
{
    for (unsigned k = 0; k < n; k++) {
        const uint64_t r = t_rand_u64(rng);
        v[k] = ((r & 7u) == 0u) ? 0 : (int32_t)(r % ((1u << 31) + 1u)) - (1 << 30);
    }
}

static void test_step_matches_reference(void **state)
{
    (void)state;
    /* The compiled gains, and random ones within the contract (|c| <= 2^30, 8 <= frac <= 46). */
    static int32_t kp[3], kd[3], kh[3][6], m1[3][3], m2v[3][3], m2w[3];
    uint64_t rng = 99;
    unsigned bad = 0;
    for (unsigned run = 0; run < 400u; run++) {
        ot_gains_t g = ot_gains_compiled;
        if (run % 2u == 1u) {
            fill_gain(kp, 3u, &rng);
            fill_gain(kd, 3u, &rng);
            fill_gain(&kh[0][0], 18u, &rng);
            fill_gain(&m1[0][0], 9u, &rng);
            fill_gain(&m2v[0][0], 9u, &rng);
            fill_gain(m2w, 3u, &rng);
            g.kp = kp;
            g.kd = kd;
            g.kh = (const int32_t(*)[6])kh;
            g.m1 = (const int32_t(*)[3])m1;
            g.m2v = (const int32_t(*)[3])m2v;
            g.m2w = m2w;
            uint8_t *const fr[] = {
                &g.kp_frac, &g.kd_frac, &g.kh_frac, &g.m1_frac, &g.m2v_frac, &g.m2w_frac
            };
            for (unsigned a = 0; a < 6u; a++) {
                *fr[a] = (uint8_t)(8u + t_rand_u64(&rng) % 39u);
            }
        }
        ot_control_q20_t c;
        assert_int_equal(ot_control_init_q20(&c, &g), OT_OK);
        ot_control_set_robust_q20(&c, (int)(run % 3u != 2u));
        assert_int_equal(ot_control_set_limit_q20(&c, (q11_20_t)(1u + t_rand_u64(&rng) % (2047u << 20))),
                         OT_OK);
        for (unsigned k = 0; k < 2000u; k++) {
            ot_control_in_q20_t in;
            memset(&in, 0, sizeof in);
            /* Realistic magnitudes mostly (metres, m/s in Q11.20, headings anywhere), any width
             * now and then, so that the products saturate and the rails disarm. */
            const int wide = (k % 4u) == 3u;
            int32_t *const f[] = { &in.x.x,      &in.x.y,      &in.d.pose.x, &in.d.pose.y, &in.v[0],
                                   &in.v[1],     &in.v[2],     &in.d.vel[0], &in.d.vel[1], &in.d.vel[2],
                                   &in.d.acc[0], &in.d.acc[1], &in.d.acc[2] };
            for (unsigned i = 0; i < 13u; i++) {
                *f[i] = wide ? rand_width(&rng) : (int32_t)(t_rand_u64(&rng) % (20u << 20)) - (10 << 20);
            }
            in.x.th = ot_i32_of_bits((uint32_t)t_rand_u64(&rng));
            in.d.pose.th = ot_i32_of_bits((uint32_t)t_rand_u64(&rng));
            ot_control_out_q20_t o1;
            ot_control_out_q20_t o2;
            memset(&o1, 0x5A, sizeof o1);
            memset(&o2, 0x5A, sizeof o2);
            const ot_err_t e1 = ot_control_step_q20(&c, &in, &o1);
            const ot_err_t e2 = ref_step(&c, &in, &o2);
            bad += (e1 != e2) || (memcmp(&o1, &o2, sizeof o1) != 0);
        }
    }
    assert_int_equal(bad, 0);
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
        cmocka_unit_test(test_matches_double_law),     cmocka_unit_test(test_saturation_corners),
        cmocka_unit_test(test_lifted_limit),           cmocka_unit_test(test_overflow_disarms),
        cmocka_unit_test(test_baseline_has_no_u_h),    cmocka_unit_test(test_errors),
        cmocka_unit_test(test_step_matches_reference),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
