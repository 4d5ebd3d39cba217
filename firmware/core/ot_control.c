/* ot_control.c: Eq. (14) + Eq. (22) in the body frame (docs/interfaces.md) and the bridge mapping. */
#include "ot_control.h"
#include "ot_fixed.h"
#include "ot_gains_widths.h"
#include "ot_kinematics.h"
#include "ot_trig.h"
#include "ot_verify.h"

/* The fractional widths the law applies, constant or read from the gains. */
typedef struct {
    unsigned kp, kd, kh, m1, m2v, m2w;
} fracs_t;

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

/* 1 when v sits on a rail (ot_at_rail_i32: INT32_MAX, INT32_MIN or INT32_MIN + 1), else 0: those
 * three are the values that v - (2^31 - 1) maps to 0, 1 and 2 modulo 2^32. */
OT_HOT uint32_t rail(int32_t v)
{
    return (((uint32_t)v - 0x7FFFFFFFu) <= 2u) ? 1u : 0u;
}

/* out = Rz(-th) in for s, c = sin th, cos th: ot_rotz_vec3_i32(-s, c, in, out) for the (x, y) part. */
OT_HOT void rotz_neg(q1_30_t s, q1_30_t c, const int32_t in[3], int32_t out[2])
{
    const int64_t x = in[0];
    const int64_t y = in[1];
    out[0] = ot_round_sat_nc_i32(c * x + s * y, 30u); /* |s|, |c| <= 2^30: |sum| <= 2^62 */
    out[1] = ot_round_sat_nc_i32(c * y - s * x, 30u);
}

/* y = round(M (b0, b1, z) / 2^frac), saturated: ot_mat3_vec_i32 on (b0, b1, z). With the gains'
 * contract (|M| <= 2^30, frac <= 46, checked at init) a row's sum stays below 1.5 2^62, where the
 * clamp of the general rounding cannot act, so it is left out. */
OT_HOT void mat3(const int32_t m[3][3], unsigned frac, const int32_t b[2], int32_t z, int32_t y[3])
{
    const int64_t x0 = b[0];
    const int64_t x1 = b[1];
    const int64_t x2 = z;
    for (unsigned i = 0; i < 3u; i++) {
        y[i] = ot_round_sat_nc_i32(m[i][0] * x0 + m[i][1] * x1 + m[i][2] * x2, frac);
    }
}

/* round(x / 2^s) as int64 for x <= INT64_MAX - 2^(s-1) (ot_rshift_round_i64 where its clamp
 * cannot act), on 32-bit words as ot_round_sat_nc_i32 forms them, but not narrowed. */
OT_HOT int64_t round_nc_i64(int64_t x, unsigned s)
{
    if (s < 32u) {
        const uint64_t h = (uint64_t)x + (1u << (s - 1u));
        const int32_t hi = ot_i32_of_bits((uint32_t)(h >> 32));
        const uint32_t lo = ((uint32_t)h >> s) | ((uint32_t)hi << (32u - s));
        return (int64_t)ot_asr_i32(hi, s) * 4294967296 + (int64_t)lo;
    }
    return ot_asr_i32((int32_t)ot_asr_i64(x + ((int64_t)1 << (s - 1u)), 32u), s - 32u);
}

/* h = K_H chi as ot_mat36_vec_i32 forms it: each half of a row rounded on its own, then the sum
 * saturated. With the gains' contract (|K_H| <= 2^30, checked at init) a half stays below
 * 1.5 2^62, where the clamp of ot_rshift_round_i64 cannot act, so it is left out. */
OT_HOT void kh_chi(const int32_t m[3][6], unsigned frac, const int32_t x[6], int32_t y[3])
{
    for (unsigned i = 0; i < 3u; i++) {
        const int64_t lo = (int64_t)m[i][0] * x[0] + (int64_t)m[i][1] * x[1] + (int64_t)m[i][2] * x[2];
        const int64_t hi = (int64_t)m[i][3] * x[3] + (int64_t)m[i][4] * x[4] + (int64_t)m[i][5] * x[5];
        y[i] = ot_sat_i64_i32(round_nc_i64(lo, frac) + round_nc_i64(hi, frac));
    }
}

/* One body, inlined twice: with the compiled widths as constants, and with any gains' own. */
OT_HOT ot_err_t law(const ot_control_q20_t *c, const ot_gains_t *g, const ot_control_in_q20_t *in,
                    ot_control_out_q20_t *out, fracs_t f)
{
    out->status = 0;

    /* chi = [e; e_dot], everything in Q11.20; the heading error is wrapped in Q3.28 first.
     * Subtracting in turns wraps modulo 2 pi for any inputs, with no int32 overflow; the
     * heading's turn also gives sin and cos (ot_sincos_q30 is exactly that). */
    const uq0_32_t th_turn = ot_rad_to_turn_i32(in->x.th, OT_Q28_FRAC);
    q11_20_t chi[6];
    chi[0] = ot_sub_sat_i32(in->d.pose.x, in->x.x);
    chi[1] = ot_sub_sat_i32(in->d.pose.y, in->x.y);
    const q3_28_t eth = ot_turn_to_rad_q28(ot_rad_to_turn_i32(in->d.pose.th, OT_Q28_FRAC) - th_turn);
    /* |eth| < 2^30: the rounding shift by 8 cannot clamp, and chi[2] is never on a rail. */
    chi[2] = ot_asr_i32(eth + 128, 8u);
    uint32_t rails = 0;
    for (unsigned i = 0; i < 3u; i++) {
        chi[3u + i] = ot_sub_sat_i32(in->d.vel[i], in->v[i]);
        rails |= rail(chi[3u + i]);
    }
    rails |= rail(chi[0]) | rail(chi[1]);

    q11_20_t a[3];
    for (unsigned i = 0; i < 3u; i++) {
        const q11_20_t kd_edot = ot_mul_sat_i32(g->kd[i], chi[3u + i], f.kd);
        const q11_20_t kp_e = ot_mul_sat_i32(g->kp[i], chi[i], f.kp);
        a[i] = ot_add_sat_i32(ot_add_sat_i32(in->d.acc[i], kd_edot), kp_e);
        rails |= rail(a[i]);
    }

    q1_30_t s;
    q1_30_t co;
    ot_sincos_turn_q30(th_turn, &s, &co);

    q11_20_t body[2];
    q11_20_t u0[3];
    q11_20_t m2[3];
    rotz_neg(s, co, a, body);
    mat3(g->m1, f.m1, body, a[2], u0);
    rotz_neg(s, co, in->v, body);
    mat3(g->m2v, f.m2v, body, in->v[2], m2);
    const q11_20_t w2 = ot_mul_q20(in->v[2], in->v[2]);
    rails |= rail(w2);
    for (unsigned i = 0; i < 3u; i++) {
        u0[i] = ot_add_sat_i32(ot_add_sat_i32(u0[i], m2[i]), ot_mul_sat_i32(g->m2w[i], w2, f.m2w));
        rails |= rail(u0[i]);
    }

    if (c->robust) {
        q11_20_t h[3];
        kh_chi(g->kh, f.kh, chi, h);
        rails |= rail(h[0]) | rail(h[1]) | rail(h[2]);
        rotz_neg(s, co, h, body);
        mat3(g->m1, f.m1, body, h[2], out->u_h);
        out->status |= OT_STATUS_ROBUST;
    } else {
        out->u_h[0] = 0;
        out->u_h[1] = 0;
        out->u_h[2] = 0;
    }
    for (unsigned i = 0; i < 3u; i++) {
        out->u[i] = ot_add_sat_i32(u0[i], out->u_h[i]);
        rails |= rail(out->u_h[i]) | rail(out->u[i]);
    }

    out->e[0] = chi[0];
    out->e[1] = chi[1];
    out->e[2] = chi[2];
    if (rails != 0u) {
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

/* The law in the order and with the roundings of its definition: Rz(-th) of a vector rounded,
 * then M1 or M2V applied and rounded (ot_rotz_vec3_i32, ot_mat3_vec_i32), each sum saturated. */
ot_err_t ot_control_step_q20(const ot_control_q20_t *c, const ot_control_in_q20_t *in,
                             ot_control_out_q20_t *out)
{
    OT_VERIFY_PTR(out);
    const ot_gains_t *g = ((c == 0) || (in == 0)) ? 0 : c->g;
    if (g == 0) {
        /* Nothing to evaluate: e, u and u_h read zero, the bridges are off. */
        out->status = 0;
        for (unsigned i = 0; i < 3u; i++) {
            out->e[i] = 0;
            out->u[i] = 0;
            out->u_h[i] = 0;
        }
        const int arg = (c == 0) || (in == 0);
        ot_control_disarm_q20(out, arg ? OT_STATUS_ERR_ARG : OT_STATUS_ERR_STATE);
        return arg ? OT_ERR_ARG : OT_ERR_STATE;
    }
    if (g == &ot_gains_compiled) {
        const fracs_t compiled = { OT_KP_FRAC, OT_KD_FRAC, OT_KH_FRAC, OT_M1_FRAC, OT_M2V_FRAC, OT_M2W_FRAC };
        return law(c, g, in, out, compiled);
    }
    const fracs_t own = { g->kp_frac, g->kd_frac, g->kh_frac, g->m1_frac, g->m2v_frac, g->m2w_frac };
    return law(c, g, in, out, own);
}
