/* ot_kinematics.h: Eq. (1), wheel rim speeds <-> world-frame velocity Xdot_C, and frame rotation.
 * Formats: velocities Q11.20 (m/s, rad/s), heading Q3.28, sin/cos Q1.30; matrices from ot_gains_t. */
#ifndef OT_KINEMATICS_H
#define OT_KINEMATICS_H

#include "ot_fixed.h"
#include "ot_gains.h"
#include "ot_types.h"

/* out = Rz(t) in for the (x, y) part; the third component is copied. s, c = sin t, cos t.
 * Rz(-t) is obtained by passing -s. Scaling and overflow: Q(f) * Q1.30 sums two int64 products
 * (< 2^62 each), shifted by 30 and saturated; out has the format of in. out must not alias in. */
OT_HOT void ot_rotz_vec3_i32(q1_30_t s, q1_30_t c, const int32_t in[3], int32_t out[3])
{
    const int64_t x = in[0];
    const int64_t y = in[1];
    /* Each sum lies within 2^63 - 2^31 for any int32 operands: the clamp never acts. */
    out[0] = ot_round_sat_nc_i32(c * x - s * y, 30u);
    out[1] = ot_round_sat_nc_i32(s * x + c * y, 30u);
    out[2] = in[2];
}

/* Eq. (1): v = K_C^T(theta) Xdot = KIN Rz(-theta) Xdot. Saturates per component. */
void ot_kin_body_to_wheel_q20(const ot_gains_t *g, q3_28_t th, const q11_20_t xdot[3], q11_20_t v[3]);

/* The inverse of Eq. (1): Xdot = Rz(theta) KIN_INV v. Saturates per component. */
void ot_kin_wheel_to_body_q20(const ot_gains_t *g, q3_28_t th, const q11_20_t v[3], q11_20_t xdot[3]);

#endif /* OT_KINEMATICS_H */
