/* ot_types.h: the fixed-point types, error codes and pose structs shared by every core module.
 * Formats: q11_20_t (m, m/s, m/s^2, u), q3_28_t (rad, wrapped to [-pi, pi)), q1_30_t (sin, cos),
 * uq0_32_t (angle as a fraction of one turn, 2^32 = 2 pi, so wrapping is free). */
#ifndef OT_TYPES_H
#define OT_TYPES_H

#include <stdint.h>

#include "ot_protocol.h"

typedef int32_t q11_20_t;  /* value * 2^20, range +-2048 */
typedef int32_t q3_28_t;   /* value * 2^28, range +-8 */
typedef int32_t q1_30_t;   /* value * 2^30, range +-2 */
typedef uint32_t uq0_32_t; /* turns * 2^32; unsigned so that wrap-around is defined */

/* The fraction bits of hil/msg/protocol.toml's [format], which the bench converts with too. */
#define OT_Q20_FRAC OT_FORMAT_Q20
#define OT_Q28_FRAC OT_FORMAT_Q28
#define OT_Q30_FRAC OT_FORMAT_Q30
#define OT_Q20_ONE  ((q11_20_t)1 << OT_Q20_FRAC)
#define OT_Q30_ONE  ((q1_30_t)1 << OT_Q30_FRAC)

/* pi in Q3.28 and Q1.30, rounded to nearest (pi * 2^28 = 843314856.53). */
#define OT_PI_Q28      ((q3_28_t)843314857)
#define OT_HALF_PI_Q30 ((q1_30_t)1686629713)

_Static_assert((OT_Q28_FRAC == 28) && (OT_Q30_FRAC == 30), "the pi constants above are in these formats");
_Static_assert(sizeof(int64_t) == 8 && sizeof(int32_t) == 4, "exact-width integers");

/* Error codes returned by every fallible core function; 0 is success. */
typedef enum {
    OT_OK = 0,
    OT_ERR_ARG = -1,      /* null pointer or argument out of its documented range */
    OT_ERR_RANGE = -2,    /* a constant or input outside the range its format allows */
    OT_ERR_OVERFLOW = -3, /* an intermediate result saturated */
    OT_ERR_STATE = -4     /* call out of order (not initialised, nothing loaded) */
} ot_err_t;

/* Pose of the geometric centre C in the world frame. */
typedef struct {
    q11_20_t x; /* m */
    q11_20_t y; /* m */
    q3_28_t th; /* rad, [-pi, pi) */
} ot_pose_q_t;

/* One sample of a desired trajectory: X_d, Xdot_d, Xddot_d.
 * vel and acc are (x, y, theta) components in Q11.20 (m/s, rad/s; m/s^2, rad/s^2). */
typedef struct {
    ot_pose_q_t pose;
    q11_20_t vel[3];
    q11_20_t acc[3];
} ot_traj_point_t;

#endif /* OT_TYPES_H */
