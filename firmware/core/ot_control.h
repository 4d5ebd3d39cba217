/* ot_control.h: the robust tracking law, Eq. (14) in the stable sign convention plus U_H of Eq. (22),
 * ending at a duty per wheel. Formats: all vectors Q11.20 (u, duty: 1.0 = full supply), heading Q3.28. */
#ifndef OT_CONTROL_H
#define OT_CONTROL_H

#include "ot_gains.h"
#include "ot_protocol.h"
#include "ot_types.h"

/* The OT_STATUS_* bits reported by every step (actuators_t.status, telemetry_t.status) come from
 * the shared source, hil/msg/protocol.toml. ERR_ODOMETRY, ERR_TRAJ and ERR_SEQ are set by the
 * caller; DISARMED means an error forced every bridge off. */

/* Controller instance (CMSIS style): init binds gains, reset restores the defaults, step is pure. */
typedef struct {
    const ot_gains_t *g;
    q11_20_t u_limit; /* |duty_i| <= u_limit; 1.0 is the supply limit */
    uint8_t robust;   /* 1: U_H of Eq. (22); 0: the paper's non-robust baseline, U_H = 0 */
} ot_control_q20_t;

typedef struct {
    ot_pose_q_t x;     /* estimated X_C */
    q11_20_t v[3];     /* estimated Xdot_C */
    ot_traj_point_t d; /* X_d, Xdot_d, Xddot_d */
} ot_control_in_q20_t;

typedef struct {
    q11_20_t e[3];    /* X_d - X_C, e_theta wrapped to [-pi, pi) */
    q11_20_t u[3];    /* unsaturated normalised input U (Eq. 14) */
    q11_20_t u_h[3];  /* robust compensation U_H (Eq. 22); 0 in the baseline */
    q11_20_t duty[3]; /* u clipped to +-u_limit; 0 when disarmed (the board maps it to PWM) */
    uint32_t status;  /* OT_STATUS_* */
} ot_control_out_q20_t;

/* Binds and checks the gains (ot_gains_check), then resets. */
ot_err_t ot_control_init_q20(ot_control_q20_t *c, const ot_gains_t *g);

/* Robust mode on, u_limit = 1.0. */
void ot_control_reset_q20(ot_control_q20_t *c);

/* Selects U_H (robust != 0) or the baseline U_H = 0. */
void ot_control_set_robust_q20(ot_control_q20_t *c, int robust);

/* Sets |u_i| <= limit; 0 < limit <= 2047. The bench lifts it above 1.0 for the paper scenarios. */
ot_err_t ot_control_set_limit_q20(ot_control_q20_t *c, q11_20_t limit);

/* One control step; pure: reads the instance and the inputs, writes only *out.
 *   a   = Xdd_d + K_D e_dot + K_P e + [robust] K_H chi,     chi = [e; e_dot]
 *   U   = M1 Rz(-th) a + M2V Rz(-th) Xdot + M2W thdot^2,   U_H = M1 Rz(-th) K_H chi
 * Scaling and overflow: every product is int64 and each vector is rounded once to Q11.20 and
 * saturated; a value on a rail marks OT_STATUS_ERR_OVERFLOW, which disarms the bridges (duty 0)
 * and returns OT_ERR_OVERFLOW. Saturation of u to the limit is normal operation, not an error.
 * Calling context: once per control period, after odometry and trajectory evaluation. */
ot_err_t ot_control_step_q20(const ot_control_q20_t *c, const ot_control_in_q20_t *in,
                             ot_control_out_q20_t *out);

/* Forces out to the disarmed state with the given error status bits. */
void ot_control_disarm_q20(ot_control_out_q20_t *out, uint32_t status);

#endif /* OT_CONTROL_H */
