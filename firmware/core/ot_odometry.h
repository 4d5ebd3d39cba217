/* ot_odometry.h: dead reckoning of X_C and Xdot_C from three free-running wheel encoder counters.
 * Formats: pose out in Q11.20 m / Q3.28 rad, velocity Q11.20; inside, Q31.32 m and 2^-64 turns. */
#ifndef OT_ODOMETRY_H
#define OT_ODOMETRY_H

#include "ot_gains.h"
#include "ot_types.h"

#ifndef OT_ODOM_WINDOW_MAX
#define OT_ODOM_WINDOW_MAX 16u /* longest velocity window, control periods */
#endif

/* Odometry instance. Counters may be 16 or 32 bits wide; differences are taken modulo
 * the counter width, so a counter may wrap between two updates as long as the wheel turns
 * less than half the counter range per control period. */
typedef struct {
    const ot_gains_t *g;
    int64_t x_q32; /* m, Q31.32 */
    int64_t y_q32;
    uint64_t th_turn64;                      /* heading, turns * 2^64: wraps for free */
    int32_t hist_q32[OT_ODOM_WINDOW_MAX][3]; /* wheel travel per period, m, Q0.32 */
    int64_t sum_q32[3];                      /* travel over the window */
    int64_t rate_q16;                        /* 1 / window duration, s^-1, Q16 */
    q11_20_t vel[3];                         /* world-frame velocity estimate */
    uint32_t last[3];                        /* previous raw counts */
    uint8_t window;
    uint8_t head;
    uint8_t primed;
    uint8_t kin_small; /* every |KIN_INV| <= 2^30 (ot_odom_init): its products need no clamp */
} ot_odom_t;

/* Binds the gains and sets the velocity window (1..OT_ODOM_WINDOW_MAX periods of
 * g->control_period_us, which must be >= 100 us). The pose starts at zero, unprimed. */
ot_err_t ot_odom_init(ot_odom_t *o, const ot_gains_t *g, uint8_t window);

/* Sets the pose to x0 (null: zero), the velocity to zero, and waits for the next counts to
 * prime the counters (that update moves nothing). */
void ot_odom_reset(ot_odom_t *o, const ot_pose_q_t *x0);

/* One control period with 32-bit counters. Returns OT_ERR_OVERFLOW when a wheel's travel in
 * one period reached 0.5 m or the pose left the Q11.20 range (values are then saturated). */
ot_err_t ot_odom_update_u32(ot_odom_t *o, const uint32_t counts[3]);

/* The same for 16-bit counters. */
ot_err_t ot_odom_update_u16(ot_odom_t *o, const uint16_t counts[3]);

/* The current pose estimate X_C (heading wrapped to [-pi, pi)). */
void ot_odom_pose_q20(const ot_odom_t *o, ot_pose_q_t *x);

/* The current velocity estimate Xdot_C: the mean over the window, rotated at the window's
 * middle heading; it lags the true velocity by half the window. */
void ot_odom_velocity_q20(const ot_odom_t *o, q11_20_t v[3]);

#endif /* OT_ODOMETRY_H */
