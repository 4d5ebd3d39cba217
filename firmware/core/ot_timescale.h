/* ot_timescale.h: saturation-aware time scaling (Dahl and Nielsen, 1990): the path's clock slows while |u|
 * would pass its limit. Formats: the clock's rate s Q2.30 (1.0 = 2^30), s_dot and u Q11.20, lag us in Q16. */
#ifndef OT_TIMESCALE_H
#define OT_TIMESCALE_H

#include "ot_types.h"

/* The path is evaluated at its own time tau, d tau / dt = s, and its feedforward follows by the chain rule:
 *   Xdot_d = s X'(tau),   Xddot_d = s^2 X''(tau) + s_dot X'(tau)
 * where X' and X'' are the path's derivatives at the nominal rate (ot_traj_eval_q20 at time tau).
 * Each period the law's unsaturated |u| = max_i |u_i| sets a target rate from the ratio of the |u| the
 * supply leaves (u_avail) to the one the step needed:
 *   target = min(1, s u_avail / |u|)
 * and s moves 1/2^lag_shift of the way towards it, by at most fall_step down or rise_step up, within
 * [s_min, 1]. s is linear between steps, so the path clock falls behind the wall clock by
 * (1 - (s_prev + s) / 2) dt over a step, and s_dot is (s - s_prev) / dt. */

/* The law's settings, in the units a designer thinks in. */
typedef struct {
    q1_30_t headroom;    /* share of the |u| limit the law may ask for before the clock slows, (0, 1] */
    q1_30_t s_min;       /* the slowest the path clock runs, (0, 1]: from s = 0 it could never recover */
    q11_20_t fall_per_s; /* the fastest s falls, 1/s, (0, 64] */
    q11_20_t rise_per_s; /* the fastest s recovers, 1/s, (0, 64] */
    uint8_t lag_shift;   /* s moves 1/2^lag_shift of the way to its target each period, 0..16 */
} ot_timescale_params_t;

/* The firmware's settings: 90 % of the limit for the feedforward leaves the feedback room to correct; a
 * fall from 1 to s_min takes under half a second and a full recovery two; the first-order lag of 16
 * periods keeps the encoder noise in u out of s, and so out of s_dot X'. */
#define OT_TIMESCALE_HEADROOM_Q30 ((q1_30_t)966367642) /* 0.9 */
#define OT_TIMESCALE_S_MIN_Q30    ((q1_30_t)(OT_Q30_ONE / 16))
#define OT_TIMESCALE_FALL_PER_S   ((q11_20_t)(2 * OT_Q20_ONE))
#define OT_TIMESCALE_RISE_PER_S   ((q11_20_t)(OT_Q20_ONE / 2))
#define OT_TIMESCALE_LAG_SHIFT    4u

/* The firmware's settings, as ot_timescale_init takes them. */
void ot_timescale_default_params(ot_timescale_params_t *p);

/* One run's time scaling: its settings for the run's limit and period, and the path clock. */
typedef struct {
    /* from ot_timescale_init */
    q11_20_t u_avail; /* round(u_limit headroom), at least 1 LSB: the |u| at which s starts to fall */
    q1_30_t s_min;
    q1_30_t fall_step; /* round(fall_per_s period), in [1, 2^30] */
    q1_30_t rise_step; /* round(rise_per_s period), in [1, 2^30] */
    uint8_t lag_shift;
    uint32_t period_us; /* the control period: s_dot is taken over no shorter an interval */
    /* the path clock */
    q1_30_t s;       /* the rate now, [s_min, 1] */
    q1_30_t s_prev;  /* the rate at the previous step */
    q11_20_t s_dot;  /* (s - s_prev) / dt over the last interval, 1/s */
    int64_t lag_q16; /* wall time minus path time, us * 2^16, in [0, 2^62] */
    int64_t last_us; /* the time of the last step */
    uint8_t primed;  /* a step has set last_us */
    uint8_t valid;   /* set by a successful ot_timescale_init only */
} ot_timescale_t;

/* Binds the settings to a run's |u| limit (Q11.20, > 0) and control period (1 us .. 2^20 us), and resets
 * the clock. OT_ERR_ARG or OT_ERR_RANGE for settings outside their ranges: the instance is then invalid,
 * ot_timescale_clock gives the wall time back and the others change nothing. */
ot_err_t ot_timescale_init(ot_timescale_t *ts, const ot_timescale_params_t *p, q11_20_t u_limit,
                           uint32_t period_us);

/* s = 1, no lag, no step yet: the start of a run. */
void ot_timescale_reset(ot_timescale_t *ts);

/* Advances the path clock to the step at now_us and returns the path's time, the time to evaluate the
 * path at: now_us less the lag, rounded to the us. A step at or before the last one advances nothing.
 * Scaling and overflow: dt is clamped to [0, 2^31) us, so (2 - s - s_prev) dt < 2^62 in Q30 us; the lag
 * saturates at 2^62 (2^46 us), and a now_us within the lag of INT64_MIN gives INT64_MIN, which no path
 * evaluates. */
int64_t ot_timescale_clock(ot_timescale_t *ts, int64_t now_us);

/* The path's feedforward at the clock's rate, in place: vel = s X', acc = s^2 X'' + s_dot X'; the pose
 * stays. Scaling: each product is int64 and rounded once; the two terms of acc add with saturation. */
void ot_timescale_scale(const ot_timescale_t *ts, ot_traj_point_t *d);

/* Chooses the next step's rate from this step's unsaturated u (Q11.20). Only a step whose u was computed
 * on the path (armed, not holding) should call it. Scaling: s u_avail < 2^61 and |u| 2^30 <= 2^61 are
 * compared in int64, and the quotient s u_avail / |u| is then below 2^30. */
void ot_timescale_update(ot_timescale_t *ts, const q11_20_t u[3]);

/* How far the path clock lags the wall clock, us, rounded; 0 for an invalid instance. */
/* A planned rate (Q2.30) for the next step: with reactive scaling it can only slow the clock further
 * (s = min(s, cap)); without, the clock follows it (s = cap). Either way s stays within [s_min, 1], so a
 * plan from rest still moves the clock. */
void ot_timescale_follow(ot_timescale_t *ts, q1_30_t cap, int reactive);

/* The clock's rate before the first step, within [s_min, 1]: a planned run's first rate. */
void ot_timescale_start(ot_timescale_t *ts, q1_30_t rate);

int64_t ot_timescale_lag_us(const ot_timescale_t *ts);

#endif /* OT_TIMESCALE_H */
