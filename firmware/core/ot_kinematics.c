/* ot_kinematics.c: Eq. (1) through the constant body-frame matrices and one rotation. */
#include "ot_kinematics.h"
#include "ot_fixed.h"
#include "ot_trig.h"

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
