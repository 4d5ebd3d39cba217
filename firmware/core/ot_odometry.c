/* ot_odometry.c: per-period wheel travel -> body displacement (Eq. 1 inverted) -> world pose. */
#include "ot_odometry.h"
#include "ot_fixed.h"
#include "ot_gains_widths.h"
#include "ot_kinematics.h"
#include "ot_trig.h"
#include "ot_verify.h"

/* 2^32 / (2 pi): radians in Q32 times this, shifted by 32, give turns * 2^32. */
#define OT_TURNS_PER_RAD_Q32  ((int64_t)683565276)
/* Positions are kept inside the Q11.20 output range. */
#define OT_ODOM_POS_LIMIT_Q32 ((int64_t)2047 << 32)

ot_err_t ot_odom_init(ot_odom_t *o, const ot_gains_t *g, uint8_t window)
{
    OT_VERIFY_PTR(o);
    OT_VERIFY_PTR(g);
    OT_VERIFY((window >= 1u) && (window <= OT_ODOM_WINDOW_MAX), OT_ERR_ARG);
    OT_VERIFY(g->control_period_us >= 100u, OT_ERR_RANGE);
    o->g = g;
    o->window = window;
    o->kin_small = 1;
    for (unsigned k = 0; k < 9u; k++) {
        const int32_t m = g->kin_inv[k / 3u][k % 3u];
        if ((m > (1 << 30)) || (m < -(1 << 30))) {
            o->kin_small = 0;
        }
    }
    o->rate_q16 = ot_div_round_i64((int64_t)1000000 << 16, (int64_t)window * g->control_period_us);
    ot_odom_reset(o, 0);
    return OT_OK;
}

void ot_odom_reset(ot_odom_t *o, const ot_pose_q_t *x0)
{
    o->x_q32 = (x0 != 0) ? (int64_t)x0->x * ((int64_t)1 << 12) : 0;
    o->y_q32 = (x0 != 0) ? (int64_t)x0->y * ((int64_t)1 << 12) : 0;
    /* Heading: Q3.28 rad -> turns * 2^32, placed in the top half of the 64-bit turn. */
    o->th_turn64 = (x0 != 0) ? ((uint64_t)ot_rad_to_turn_i32(x0->th, OT_Q28_FRAC) << 32) : 0u;
    for (unsigned k = 0; k < OT_ODOM_WINDOW_MAX; k++) {
        o->hist_q32[k][0] = 0;
        o->hist_q32[k][1] = 0;
        o->hist_q32[k][2] = 0;
    }
    for (unsigned i = 0; i < 3u; i++) {
        o->sum_q32[i] = 0;
        o->vel[i] = 0;
        o->last[i] = 0;
    }
    o->head = 0;
    o->primed = 0;
}

/* Difference of two free-running counters of `bits` width, as a signed count; no
 * implementation-defined conversion: the upper half of the modular range is negative. */
static int32_t counter_delta(uint32_t now, uint32_t before, unsigned bits)
{
    const uint32_t mask = (bits >= 32u) ? 0xFFFFFFFFu : ((1u << bits) - 1u);
    const uint32_t d = (now - before) & mask;
    const uint32_t half = (bits >= 32u) ? 0x80000000u : (1u << (bits - 1u));
    if (d < half) {
        return (int32_t)d;
    }
    return -(int32_t)(mask - d) - 1;
}

/* Encoder counts -> rim travel in Q0.32 m, saturated at +-0.5 m; wheel_frac is the gains'. */
OT_HOT int32_t travel_q32(const ot_gains_t *g, unsigned wheel_frac, int32_t counts, int *ovf)
{
    const int64_t p = (int64_t)counts * *g->wheel_m_per_count; /* Q(wheel_frac), |p| <= 2^62 */
    int32_t t;
    if (wheel_frac > 32u) {
        t = ot_round_sat_nc_i32(p, wheel_frac - 32u); /* a product of two int32: no clamp */
    } else if (wheel_frac == 32u) {
        t = ot_sat_i64_i32(p);
    } else {
        const int64_t lim = (int64_t)1 << 38;
        t = ot_sat_i64_i32(((p > lim) ? lim : ((p < -lim) ? -lim : p)) * ((int64_t)1 << (32u - wheel_frac)));
    }
    if (ot_at_rail_i32(t)) {
        *ovf = 1;
    }
    return t;
}

/* ot_mat3_vec_i32 with KIN_INV. Where its entries keep within 2^30 (so each row's sum within
 * 1.5 2^62), the rounding's clamp cannot act and is left out; else the general product. */
OT_HOT void kin_inv_mul(const ot_odom_t *o, unsigned frac, const int32_t x[3], int32_t y[3])
{
    const ot_gains_t *g = o->g;
    if (!o->kin_small) {
        ot_mat3_vec_i32(g->kin_inv, frac, x, y);
        return;
    }
    const int64_t x0 = x[0];
    const int64_t x1 = x[1];
    const int64_t x2 = x[2];
    for (unsigned i = 0; i < 3u; i++) {
        y[i] =
            ot_round_sat_nc_i32(g->kin_inv[i][0] * x0 + g->kin_inv[i][1] * x1 + g->kin_inv[i][2] * x2, frac);
    }
}

static int64_t clamp_pos(int64_t p, int *ovf)
{
    if (p > OT_ODOM_POS_LIMIT_Q32) {
        *ovf = 1;
        return OT_ODOM_POS_LIMIT_Q32;
    }
    if (p < -OT_ODOM_POS_LIMIT_Q32) {
        *ovf = 1;
        return -OT_ODOM_POS_LIMIT_Q32;
    }
    return p;
}

/* One body, inlined twice (integrate): with the compiled widths as constants, and any gains'. */
OT_HOT ot_err_t integrate_with(ot_odom_t *o, const int32_t dcount[3], unsigned wheel_frac, unsigned kin_frac)
{
    const ot_gains_t *g = o->g;
    int ovf = 0;
    int32_t ds[3];
    int32_t body[3];
    for (unsigned i = 0; i < 3u; i++) {
        ds[i] = travel_q32(g, wheel_frac, dcount[i], &ovf);
    }
    /* Body-frame displacement over the period (m, m, rad; Q0.32). */
    kin_inv_mul(o, kin_frac, ds, body);
    const int32_t body0 = body[0];
    const int32_t body1 = body[1];
    if (ot_at_rail_i32(body[0]) || ot_at_rail_i32(body[1]) || ot_at_rail_i32(body[2])) {
        ovf = 1;
    }
    /* Constant twist over the period: the chord is the body displacement rotated by the middle
     * heading and shortened by sinc(dth/2) ~ 1 - dth^2/24. */
    const int64_t dth = body[2];
    const int64_t dturn = dth * OT_TURNS_PER_RAD_Q32; /* turns * 2^64, |.| < 2^61 */
    const uint64_t mid = o->th_turn64 + (uint64_t)ot_asr_i64(dturn, 1u);
    const uq0_32_t mid32 = (uq0_32_t)(mid >> 32);
    q1_30_t s;
    q1_30_t c;
    ot_sincos_turn_q30(mid32, &s, &c);
    /* dth^2 <= 2^62 rounds to at most 2^30, so the division by 24 is of a non-negative uint32. */
    const uint32_t dth2 = (uint32_t)(((uint64_t)(dth * dth) + (1u << 31)) >> 32);
    const int64_t shrink = dth2 / 24u; /* Q32, < 2^26 */
    /* |body * shrink| < 2^57, rounded by 32: less than |body| / 64, so the difference fits. */
    body[0] = (int32_t)(body[0] - ot_asr_i64((int64_t)body[0] * shrink + ((int64_t)1 << 31), 32u));
    body[1] = (int32_t)(body[1] - ot_asr_i64((int64_t)body[1] * shrink + ((int64_t)1 << 31), 32u));
    int32_t world[3];
    ot_rotz_vec3_i32(s, c, body, world);
    o->x_q32 = clamp_pos(o->x_q32 + world[0], &ovf);
    o->y_q32 = clamp_pos(o->y_q32 + world[1], &ovf);
    o->th_turn64 += (uint64_t)dturn;

    /* Sliding window of wheel travel for the velocity estimate. */
    int32_t(*const slot)[3] = &o->hist_q32[o->head];
    int32_t sum32[3];
    q11_20_t wheel_v[3];
    const int32_t rate = (int32_t)o->rate_q16; /* <= 10^6 * 2^16 / 100 (ot_odom_init): fits int32 */
    for (unsigned i = 0; i < 3u; i++) {
        o->sum_q32[i] += (int64_t)ds[i] - (*slot)[i];
        (*slot)[i] = ds[i];
        sum32[i] = ot_sat_i64_i32(o->sum_q32[i]);
        /* Q0.32 m * Q16 s^-1 = Q48 m/s -> Q20. |sum| < 2^31 and rate <= 10^4 * 2^16 keep it < 2^61. */
        wheel_v[i] = ot_round_sat_nc_i32((int64_t)sum32[i] * rate, 28u);
    }
    o->head = (uint8_t)((o->head + 1u < o->window) ? o->head + 1u : 0u); /* head < window: no division */
    int32_t win_body[3];
    if ((sum32[0] == ds[0]) && (sum32[1] == ds[1]) && (sum32[2] == ds[2])) {
        /* A window of one period (or one whose sum equals this period's travel): the same
         * product as the body displacement above, before its shortening. */
        win_body[0] = body0;
        win_body[1] = body1;
        win_body[2] = (int32_t)dth;
    } else {
        kin_inv_mul(o, kin_frac, sum32, win_body);
    }
    /* Heading at the middle of the window: now minus half the window's turn. */
    const int64_t half_turn32 = ot_rshift_round_i64((int64_t)win_body[2] * OT_TURNS_PER_RAD_Q32, 33u);
    const uq0_32_t th_c = (uq0_32_t)((o->th_turn64 >> 32) - (uint64_t)half_turn32);
    q11_20_t vb[3];
    kin_inv_mul(o, kin_frac, wheel_v, vb);
    if (th_c != mid32) {
        /* Else the window's middle is the period's (nearly always so for a one-period window,
         * which differs only where the two roundings of half the turn part): s, c hold it. */
        ot_sincos_turn_q30(th_c, &s, &c);
    }
    ot_rotz_vec3_i32(s, c, vb, o->vel);
    return ovf ? OT_ERR_OVERFLOW : OT_OK;
}

static ot_err_t integrate(ot_odom_t *o, const int32_t dcount[3])
{
    const ot_gains_t *g = o->g;
    if (g == &ot_gains_compiled) {
        return integrate_with(o, dcount, OT_WHEEL_M_PER_COUNT_FRAC, OT_KIN_INV_FRAC);
    }
    return integrate_with(o, dcount, g->wheel_frac, g->kin_inv_frac);
}

/* Inline in both entry points, so that the counter width is a constant there. */
OT_HOT ot_err_t update(ot_odom_t *o, const uint32_t counts[3], unsigned bits)
{
    if (!o->primed) {
        for (unsigned i = 0; i < 3u; i++) {
            o->last[i] = counts[i];
        }
        o->primed = 1;
        return OT_OK;
    }
    int32_t d[3];
    for (unsigned i = 0; i < 3u; i++) {
        d[i] = counter_delta(counts[i], o->last[i], bits);
        o->last[i] = counts[i];
    }
    return integrate(o, d);
}

ot_err_t ot_odom_update_u32(ot_odom_t *o, const uint32_t counts[3])
{
    OT_VERIFY_PTR(o);
    OT_VERIFY_PTR(counts);
    OT_VERIFY(o->g != 0, OT_ERR_STATE);
    return update(o, counts, 32u);
}

ot_err_t ot_odom_update_u16(ot_odom_t *o, const uint16_t counts[3])
{
    OT_VERIFY_PTR(o);
    OT_VERIFY_PTR(counts);
    OT_VERIFY(o->g != 0, OT_ERR_STATE);
    const uint32_t wide[3] = { counts[0], counts[1], counts[2] };
    return update(o, wide, 16u);
}

void ot_odom_pose_q20(const ot_odom_t *o, ot_pose_q_t *x)
{
    /* |position| <= 2047 2^32 (clamp_pos): the rounding shift needs no clamp and fits int32. */
    x->x = (q11_20_t)ot_asr_i64(o->x_q32 + 2048, 12u);
    x->y = (q11_20_t)ot_asr_i64(o->y_q32 + 2048, 12u);
    /* Round the 64-bit turn to 32 bits before converting. */
    x->th = ot_turn_to_rad_q28((uq0_32_t)((o->th_turn64 + ((uint64_t)1 << 31)) >> 32));
}

void ot_odom_velocity_q20(const ot_odom_t *o, q11_20_t v[3])
{
    v[0] = o->vel[0];
    v[1] = o->vel[1];
    v[2] = o->vel[2];
}
