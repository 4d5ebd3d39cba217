/* ot_kinematics.c: Eq. (1) through the constant body-frame matrices and one rotation. */
#include "ot_kinematics.h"
#include "ot_fixed.h"
#include "ot_trig.h"

void ot_rotz_vec3_i32(q1_30_t s, q1_30_t c, const int32_t in[3], int32_t out[3])
{
    const int64_t x = in[0];
    const int64_t y = in[1];
    /* Each sum lies within 2^63 - 2^31 for any int32 operands: the clamp never acts. */
    out[0] = ot_round_sat_nc_i32(c * x - s * y, 30u);
    out[1] = ot_round_sat_nc_i32(s * x + c * y, 30u);
    out[2] = in[2];
}

void ot_kin_body_to_wheel_q20(const ot_gains_t *g, q3_28_t th, const q11_20_t xdot[3], q11_20_t v[3])
{
    q1_30_t s;
    q1_30_t c;
    q11_20_t body[3];
    ot_sincos_q30(th, &s, &c);
    ot_rotz_vec3_i32(-s, c, xdot, body);
    ot_mat3_vec_i32(g->kin, g->kin_frac, body, v);
}

void ot_kin_wheel_to_body_q20(const ot_gains_t *g, q3_28_t th, const q11_20_t v[3], q11_20_t xdot[3])
{
    q1_30_t s;
    q1_30_t c;
    q11_20_t body[3];
    ot_sincos_q30(th, &s, &c);
    ot_mat3_vec_i32(g->kin_inv, g->kin_inv_frac, v, body);
    ot_rotz_vec3_i32(s, c, body, xdot);
}
