/* ot_control.c: Eq. (14) + Eq. (22) in the body frame (docs/interfaces.md) and the bridge mapping. */
#include "ot_control.h"
#include "ot_fixed.h"
#include "ot_kinematics.h"
#include "ot_trig.h"
#include "ot_verify.h"

ot_err_t ot_control_init_q20(ot_control_q20_t *c, const ot_gains_t *g)
{
    OT_VERIFY_PTR(c);
    c->g = 0;
    OT_VERIFY_OK(ot_gains_check(g));
    c->g = g;
    ot_control_reset_q20(c);
    return OT_OK;
}

void ot_control_reset_q20(ot_control_q20_t *c)
{
    c->u_limit = OT_Q20_ONE;
    c->robust = 1;
}

void ot_control_set_robust_q20(ot_control_q20_t *c, int robust)
{
    c->robust = (robust != 0) ? 1u : 0u;
}

ot_err_t ot_control_set_limit_q20(ot_control_q20_t *c, q11_20_t limit)
{
    OT_VERIFY_PTR(c);
    OT_VERIFY((limit > 0) && (limit <= ((q11_20_t)2047 << OT_Q20_FRAC)), OT_ERR_ARG);
    c->u_limit = limit;
    return OT_OK;
}

void ot_control_disarm_q20(ot_control_out_q20_t *out, uint32_t status)
{
    for (unsigned i = 0; i < 3u; i++) {
        out->duty[i] = 0;
    }
    out->status = (out->status & ~OT_STATUS_ERR_MASK) | status | OT_STATUS_DISARMED;
}

static int any_rail(const int32_t *v, unsigned n)
{
    int r = 0;
    for (unsigned i = 0; i < n; i++) {
        r |= ot_at_rail_i32(v[i]);
    }
    return r;
}

ot_err_t ot_control_step_q20(const ot_control_q20_t *c, const ot_control_in_q20_t *in,
                             ot_control_out_q20_t *out)
{
    OT_VERIFY_PTR(out);
    out->status = 0;
    for (unsigned i = 0; i < 3u; i++) {
        out->e[i] = 0;
        out->u[i] = 0;
        out->u_h[i] = 0;
    }
    if ((c == 0) || (in == 0)) {
        ot_control_disarm_q20(out, OT_STATUS_ERR_ARG);
        return OT_ERR_ARG;
    }
    const ot_gains_t *g = c->g;
    if (g == 0) {
        ot_control_disarm_q20(out, OT_STATUS_ERR_STATE);
        return OT_ERR_STATE;
    }

    /* chi = [e; e_dot], everything in Q11.20; the heading error is wrapped in Q3.28 first. */
    q11_20_t chi[6];
    chi[0] = ot_sub_sat_i32(in->d.pose.x, in->x.x);
    chi[1] = ot_sub_sat_i32(in->d.pose.y, in->x.y);
    /* Subtracting in turns wraps modulo 2 pi for any inputs, with no int32 overflow. */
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
    if (any_rail(chi, 6u) || any_rail(a, 3u) || any_rail(u0, 3u) || any_rail(h, 3u) || any_rail(out->u_h, 3u)
        || any_rail(out->u, 3u) || any_rail(&w2, 1u)) {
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
