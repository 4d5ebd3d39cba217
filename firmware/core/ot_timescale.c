/* ot_timescale.c: the path clock of saturation-aware time scaling (ot_timescale.h). */
#include "ot_timescale.h"
#include "ot_fixed.h"
#include "ot_verify.h"

#define US_PER_S       ((int64_t)1000000)
#define PERIOD_MAX_US  ((uint32_t)1 << 20)
#define RATE_MAX_PER_S ((q11_20_t)64 << OT_Q20_FRAC)
#define LAG_SHIFT_MAX  16u
#define LAG_MAX_Q16    ((int64_t)1 << 62)
#define DT_MAX_US      ((int64_t)0x7FFFFFFF)

void ot_timescale_default_params(ot_timescale_params_t *p)
{
    p->headroom = OT_TIMESCALE_HEADROOM_Q30;
    p->s_min = OT_TIMESCALE_S_MIN_Q30;
    p->fall_per_s = OT_TIMESCALE_FALL_PER_S;
    p->rise_per_s = OT_TIMESCALE_RISE_PER_S;
    p->lag_shift = (uint8_t)OT_TIMESCALE_LAG_SHIFT;
}

/* A rate in 1/s (Q11.20, <= 64) over one period, in Q2.30: rate 2^10 period < 2^56 before the division. */
static q1_30_t per_step(q11_20_t per_s, uint32_t period_us)
{
    const int64_t q = ot_div_round_i64((int64_t)per_s * 1024 * (int64_t)period_us, US_PER_S);
    return (q1_30_t)((q < 1) ? 1 : ((q > OT_Q30_ONE) ? OT_Q30_ONE : q));
}

ot_err_t ot_timescale_init(ot_timescale_t *ts, const ot_timescale_params_t *p, q11_20_t u_limit,
                           uint32_t period_us)
{
    OT_VERIFY_PTR(ts);
    ts->valid = 0;
    OT_VERIFY_PTR(p);
    OT_VERIFY((p->headroom > 0) && (p->headroom <= OT_Q30_ONE), OT_ERR_RANGE);
    OT_VERIFY((p->s_min > 0) && (p->s_min <= OT_Q30_ONE), OT_ERR_RANGE);
    OT_VERIFY((p->fall_per_s > 0) && (p->fall_per_s <= RATE_MAX_PER_S), OT_ERR_RANGE);
    OT_VERIFY((p->rise_per_s > 0) && (p->rise_per_s <= RATE_MAX_PER_S), OT_ERR_RANGE);
    OT_VERIFY(p->lag_shift <= LAG_SHIFT_MAX, OT_ERR_RANGE);
    OT_VERIFY(u_limit > 0, OT_ERR_ARG);
    OT_VERIFY((period_us >= 1u) && (period_us <= PERIOD_MAX_US), OT_ERR_ARG);
    const q11_20_t avail = ot_mul_sat_i32(u_limit, p->headroom, OT_Q30_FRAC); /* <= u_limit */
    ts->u_avail = (avail < 1) ? 1 : avail;
    ts->s_min = p->s_min;
    ts->fall_step = per_step(p->fall_per_s, period_us);
    ts->rise_step = per_step(p->rise_per_s, period_us);
    ts->lag_shift = p->lag_shift;
    ts->period_us = period_us;
    ts->valid = 1;
    ot_timescale_reset(ts);
    return OT_OK;
}

void ot_timescale_reset(ot_timescale_t *ts)
{
    ts->s = OT_Q30_ONE;
    ts->s_prev = OT_Q30_ONE;
    ts->s_dot = 0;
    ts->lag_q16 = 0;
    ts->last_us = 0;
    ts->primed = 0;
}

/* The lag in whole microseconds: lag_q16 <= 2^62, so adding the half cannot overflow. */
static int64_t lag_whole_us(const ot_timescale_t *ts)
{
    return (ts->lag_q16 + ((int64_t)1 << 15)) >> 16;
}

int64_t ot_timescale_clock(ot_timescale_t *ts, int64_t now_us)
{
    if ((ts == 0) || !ts->valid) {
        return now_us;
    }
    if (!ts->primed) {
        ts->primed = 1;
        ts->last_us = now_us;
        ts->s_prev = ts->s;
        ts->s_dot = 0;
    } else if (now_us > ts->last_us) {
        /* now > last, so the difference is positive and exact in uint64 */
        const uint64_t gap = (uint64_t)now_us - (uint64_t)ts->last_us;
        const int64_t dt = (gap > (uint64_t)DT_MAX_US) ? DT_MAX_US : (int64_t)gap;
        ts->last_us = now_us;
        /* (1 - (s_prev + s) / 2) dt in Q16 us: (2^31 - s_prev - s) dt / 2^15, both factors >= 0. */
        const int64_t behind = 2 * (int64_t)OT_Q30_ONE - ts->s_prev - ts->s;
        const int64_t lag = ts->lag_q16 + ((behind * dt + ((int64_t)1 << 14)) >> 15);
        ts->lag_q16 = (lag > LAG_MAX_Q16) ? LAG_MAX_Q16 : lag;
        /* s_dot = ds 10^6 / (dt 2^10) in Q11.20 from ds in Q2.30: |ds| < 2^30 keeps the product below
         * 2^50; a lost sample's longer dt is used, a shorter one than the period is not (ds is bounded
         * per period, so s_dot stays within the rates). */
        const int64_t span = (dt > (int64_t)ts->period_us) ? dt : (int64_t)ts->period_us;
        const int64_t ds = (int64_t)ts->s - ts->s_prev;
        ts->s_dot = ot_sat_i64_i32(ot_div_round_i64(ds * US_PER_S, span * 1024));
        ts->s_prev = ts->s;
    }
    const int64_t lag = lag_whole_us(ts); /* <= 2^46 */
    return (now_us >= INT64_MIN + lag) ? now_us - lag : INT64_MIN;
}

void ot_timescale_scale(const ot_timescale_t *ts, ot_traj_point_t *d)
{
    if ((ts == 0) || (d == 0) || !ts->valid) {
        return;
    }
    /* s^2 in Q2.30: s <= 2^30, so s^2 + half < 2^61 and the result is at most 2^30. */
    const q1_30_t s2 = (q1_30_t)(((int64_t)ts->s * ts->s + ((int64_t)1 << 29)) >> 30);
    for (unsigned i = 0; i < 3u; i++) {
        const q11_20_t x1 = d->vel[i];
        d->vel[i] = ot_mul_sat_i32(ts->s, x1, OT_Q30_FRAC);
        d->acc[i] = ot_add_sat_i32(ot_mul_sat_i32(s2, d->acc[i], OT_Q30_FRAC),
                                   ot_mul_sat_i32(ts->s_dot, x1, OT_Q20_FRAC));
    }
}

void ot_timescale_update(ot_timescale_t *ts, const q11_20_t u[3])
{
    if ((ts == 0) || (u == 0) || !ts->valid) {
        return;
    }
    int64_t need = 0; /* max |u_i|, as int64 so that |INT32_MIN| is exact */
    for (unsigned i = 0; i < 3u; i++) {
        const int64_t a = (u[i] < 0) ? -(int64_t)u[i] : (int64_t)u[i];
        need = (a > need) ? a : need;
    }
    const int64_t s = ts->s;
    const int64_t room = s * ts->u_avail; /* s u_avail in Q2.50, < 2^61 */
    int64_t target = OT_Q30_ONE;
    if ((need > 0) && (room < (need << 30))) {
        target = (room + need / 2) / need; /* round(s u_avail / |u|), in [0, 2^30) */
    }
    /* delta / 2^lag_shift rounded away from zero: any difference moves s, so it reaches its target (and
     * 1 exactly, where the scaled path is the path itself). */
    const int64_t delta = target - s;
    const int64_t up = ((int64_t)1 << ts->lag_shift) - 1;
    int64_t step = (delta >= 0) ? ((delta + up) >> ts->lag_shift) : -((up - delta) >> ts->lag_shift);
    step = (step < -(int64_t)ts->fall_step) ? -(int64_t)ts->fall_step : step;
    step = (step > (int64_t)ts->rise_step) ? (int64_t)ts->rise_step : step;
    int64_t next = s + step;
    next = (next < ts->s_min) ? ts->s_min : next;
    next = (next > OT_Q30_ONE) ? OT_Q30_ONE : next;
    ts->s = (q1_30_t)next;
}

int64_t ot_timescale_lag_us(const ot_timescale_t *ts)
{
    return ((ts == 0) || !ts->valid) ? 0 : lag_whole_us(ts);
}

static q1_30_t within_rates(const ot_timescale_t *ts, int64_t s)
{
    return (q1_30_t)((s < ts->s_min) ? ts->s_min : ((s > OT_Q30_ONE) ? OT_Q30_ONE : s));
}

void ot_timescale_follow(ot_timescale_t *ts, q1_30_t cap, int reactive)
{
    if ((ts == 0) || !ts->valid) {
        return;
    }
    const int64_t next = (reactive && (ts->s < cap)) ? (int64_t)ts->s : (int64_t)cap;
    ts->s = within_rates(ts, next);
}

void ot_timescale_start(ot_timescale_t *ts, q1_30_t rate)
{
    if ((ts == 0) || !ts->valid) {
        return;
    }
    ts->s = within_rates(ts, rate);
    ts->s_prev = ts->s;
}
