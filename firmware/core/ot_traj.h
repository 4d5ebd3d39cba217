/* ot_traj.h: desired trajectories X_d, Xdot_d, Xddot_d: the rose (Eq. 28), astroid (Eq. 30),
 * circle (Eq. 31) and an uploaded path of polynomial segments. Formats: Q11.20, heading Q3.28. */
#ifndef OT_TRAJ_H
#define OT_TRAJ_H

#include "ot_protocol.h"
#include "ot_types.h"

/* OT_PATH_MAX_SEGMENTS, OT_PATH_COEFFS (quintic segments), OT_PATH_MIN_DURATION_US (keeps 1/T^2
 * inside Q11.20) and the OT_TRAJ_* codes come from the shared source, hil/msg/protocol.toml. */
typedef int32_t ot_traj_kind_t; /* one of OT_TRAJ_* */

/* One path segment: p_k(u) = sum_j coeff[k][j] u^j for u = tau / duration in [0, 1], for
 * k = x (m), y (m), theta (rad, unwrapped within the segment). Coefficients in Q11.20. */
typedef struct {
    uint32_t duration_us;
    q11_20_t coeff[3][OT_PATH_COEFFS];
} ot_path_segment_t;

/* A waypoint path: segments played back to back from the trajectory's start time. */
typedef struct {
    ot_path_segment_t seg[OT_PATH_MAX_SEGMENTS];
    int64_t begin_us[OT_PATH_MAX_SEGMENTS]; /* start of each segment, from the path start */
    int64_t
        inv_t_q40[OT_PATH_MAX_SEGMENTS]; /* 1 / duration, s^-1, Q40 (Q20 is too coarse for long segments) */
    int64_t inv_t2_q40[OT_PATH_MAX_SEGMENTS]; /* 1 / duration^2, s^-2, Q40 */
    uint16_t n;
} ot_path_t;

typedef struct {
    ot_traj_kind_t kind;
    int64_t start_us;  /* the trajectory starts (sigma = 0) at this time */
    int64_t t0_us;     /* Eq. 28/30: duration t0; circle: period (Eq. 31 has 40 s) */
    q11_20_t c1;       /* rose, astroid: 8 pi / t0; circle: 2 pi / t0 */
    q11_20_t c2;       /* rose, astroid: 8 pi / t0^2; circle: (2 pi / t0)^2 */
    uint64_t t0_recip; /* floor(2^63 / t0): division by t0 as a multiplication (div_t0) */
    const ot_path_t *path;
    uint16_t cursor; /* current path segment */
    uint8_t valid;   /* set by a successful ot_traj_init only */
} ot_traj_t;

/* Empties a path. */
void ot_path_clear(ot_path_t *p);

/* Appends one segment; OT_ERR_RANGE when the path is full or the duration is outside
 * [OT_PATH_MIN_DURATION_US, 2^31) us. */
ot_err_t ot_path_append(ot_path_t *p, const ot_path_segment_t *seg);

/* Sets up a trajectory; on failure the instance is left invalid and ot_traj_eval_q20 refuses it. t0 (rose, astroid: duration; circle: period) must lie in
 * [1 s, 2^31 us); path is used only by OT_TRAJ_PATH and must then hold a segment. */
ot_err_t ot_traj_init(ot_traj_t *tr, ot_traj_kind_t kind, int64_t t0_us, int64_t start_us,
                      const ot_path_t *path);

/* Evaluates X_d, Xdot_d, Xddot_d at time t_us. Before the start every path rests at its first
 * point, and the rose, astroid and path rest at their end point after it; the circle repeats.
 * The rose's heading is atan2(y'(sigma), x'(sigma)), its limit where sigma_dot = 0.
 * Scaling and overflow: the normalised time s = tau/t0 is Q2.30; every geometric term is formed
 * in int64 from Q1.30 sines (< 2^34) and rounded once to Q11.20; rate products are int64 and
 * saturate only when narrowed (that is reported as OT_ERR_OVERFLOW). */
ot_err_t ot_traj_eval_q20(ot_traj_t *tr, int64_t t_us, ot_traj_point_t *out);

#endif /* OT_TRAJ_H */
