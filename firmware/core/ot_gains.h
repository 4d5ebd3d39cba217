/* ot_gains.h: the robot's controller constants as the core sees them, bound from the generated header.
 * Formats: each array holds round(value * 2^frac) in int32 with its own frac (docs/interfaces.md). */
#ifndef OT_GAINS_H
#define OT_GAINS_H

#include "ot_types.h"

/* Pointers into the generated static const arrays (a struct of copies could not be a
 * constant initializer in C). Tests build their own instances to reach saturation corners. */
typedef struct {
    const int32_t *kp;                /* K_P diagonal, s^-2 */
    const int32_t *kd;                /* K_D diagonal, s^-1 */
    const int32_t (*kh)[6];           /* K_H (3x6) on chi = [e; e_dot] */
    const int32_t (*m1)[3];           /* M~1(0); M~1(theta) = M1 Rz(-theta) */
    const int32_t (*m2v)[3];          /* velocity part of M~2 in the body frame */
    const int32_t *m2w;               /* centripetal part of M~2, times thetadot^2 */
    const int32_t (*kin)[3];          /* K_C^T(0): wheel rim speeds from body velocity (Eq. 1) */
    const int32_t (*kin_inv)[3];      /* its inverse */
    const int32_t *wheel_m_per_count; /* rim travel per encoder count, m */
    uint8_t kp_frac, kd_frac, kh_frac, m1_frac, m2v_frac, m2w_frac, kin_frac, kin_inv_frac;
    uint8_t wheel_frac;
    uint32_t control_period_us;
    uint32_t encoder_cpr;
    const char *robot_sha256;
    const char *tool_version;
} ot_gains_t;

/* The gains compiled in from gains/<robot>_gains.h (selected by OT_GAINS_HEADER; the build
 * always names one, the default is for a file compiled alone). */
#ifndef OT_GAINS_HEADER
#define OT_GAINS_HEADER "paper_robot_gains.h"
#endif
extern const ot_gains_t ot_gains_compiled;

/* Checks that every constant meets the contract the core's overflow reasoning rests on:
 * 8 <= frac <= 46 and |c| <= 2^30 for every array, 1 <= period. OT_ERR_RANGE otherwise. */
ot_err_t ot_gains_check(const ot_gains_t *g);

#endif /* OT_GAINS_H */
