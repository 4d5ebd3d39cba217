/* ot_traj.c: closed-form trajectories through sigma(t), and polynomial path playback. */
#include "ot_traj.h"
#include "ot_fixed.h"
#include "ot_trig.h"
#include "ot_verify.h"

#define US_PER_S    ((int64_t)1000000)
#define HALF_PI_Q28 ((q3_28_t)421657428)

void ot_path_clear(ot_path_t *p)
{
    p->n = 0;
}

ot_err_t ot_path_append(ot_path_t *p, const ot_path_segment_t *seg)
{
    OT_VERIFY_PTR(p);
    OT_VERIFY_PTR(seg);
    OT_VERIFY(p->n < OT_PATH_MAX_SEGMENTS, OT_ERR_RANGE);
    OT_VERIFY((seg->duration_us >= OT_PATH_MIN_DURATION_US) && (seg->duration_us < 0x80000000u),
              OT_ERR_RANGE);
    const uint16_t k = p->n;
    p->seg[k] = *seg;
    p->begin_us[k] = (k == 0u) ? 0 : p->begin_us[k - 1u] + p->seg[k - 1u].duration_us;
    /* 1/T in Q40 (< 20 * 2^40), then 1/T^2 = (1/T) * 10^6 / T by quotient and remainder,
     * since (1/T in Q40) * 10^6 would overflow int64. */
    const int64_t t = seg->duration_us;
    const int64_t inv = ot_div_round_i64(US_PER_S << 40, t);
    p->inv_t_q40[k] = inv;
    p->inv_t2_q40[k] = (inv / t) * US_PER_S + ot_div_round_i64((inv % t) * US_PER_S, t);
    p->n = (uint16_t)(k + 1u);
    return OT_OK;
}

ot_err_t ot_traj_init(ot_traj_t *tr, ot_traj_kind_t kind, int64_t t0_us, int64_t start_us,
                      const ot_path_t *path)
{
    OT_VERIFY_PTR(tr);
    tr->valid = 0;
    OT_VERIFY((kind == OT_TRAJ_ROSE) || (kind == OT_TRAJ_ASTROID) || (kind == OT_TRAJ_CIRCLE)
                  || (kind == OT_TRAJ_PATH),
              OT_ERR_ARG);
    if (kind == OT_TRAJ_PATH) {
        OT_VERIFY_PTR(path);
        OT_VERIFY(path->n > 0u, OT_ERR_STATE);
    } else {
        OT_VERIFY((t0_us >= US_PER_S) && (t0_us < ((int64_t)1 << 31)), OT_ERR_RANGE);
    }
    OT_VERIFY((start_us > -((int64_t)1 << 60)) && (start_us < ((int64_t)1 << 60)), OT_ERR_RANGE);
    tr->kind = kind;
    tr->start_us = start_us;
    tr->t0_us = t0_us;
    tr->path = path;
    tr->cursor = 0;
    tr->c1 = 0;
    tr->c2 = 0;
    tr->t0_recip = 0;
    if (kind != OT_TRAJ_PATH) {
        tr->t0_recip = ((uint64_t)1 << 63) / (uint64_t)t0_us;
        /* 8 pi / t0 in Q2.36 (rad/s); 8 * pi_q28 * 2^8 * 10^6 < 1.8e18 fits int64. */
        const int64_t r36 = ot_div_round_i64((int64_t)OT_PI_Q28 * 8 * 256 * US_PER_S, t0_us);
        if (kind == OT_TRAJ_CIRCLE) {
            const int64_t w36 = r36 / 4; /* 2 pi / t0 */
            tr->c1 = (q11_20_t)ot_rshift_round_i64(w36, 16u);
            tr->c2 = (q11_20_t)ot_rshift_round_i64((int64_t)tr->c1 * w36, 36u);
        } else {
            tr->c1 = (q11_20_t)ot_rshift_round_i64(r36, 16u);
            tr->c2 = (q11_20_t)ot_rshift_round_i64(ot_div_round_i64(r36 * US_PER_S, t0_us), 16u);
        }
    }
    tr->valid = 1;
    return OT_OK;
}

/* floor(n / t0) for n < 2^63, exactly, from the reciprocal r = floor(2^63 / t0): n r / 2^63
 * exceeds n / t0 - 1 (n < 2^63), so its floor is the quotient or one less, and the remainder
 * tells which. The 64 x 64 product's top half from four 32 x 32 ones: n1 < 2^31 and r1 < 2^12
 * (t0 >= 10^6) keep the middle sum below 2^64. */
static uint64_t div_t0(const ot_traj_t *tr, uint64_t n)
{
    const uint64_t r = tr->t0_recip;
    const uint32_t n0 = (uint32_t)n;
    const uint32_t n1 = (uint32_t)(n >> 32);
    const uint32_t r0 = (uint32_t)r;
    const uint32_t r1 = (uint32_t)(r >> 32);
    const uint64_t mid = (uint64_t)n1 * r0 + (uint64_t)n0 * r1 + (((uint64_t)n0 * r0) >> 32);
    uint64_t q = (((uint64_t)n1 * r1) << 1) + (mid >> 31);
    const uint64_t t0 = (uint64_t)tr->t0_us;
    if (n - q * t0 >= t0) {
        q++;
    }
    return q;
}

/* Q1.30-scaled int64 -> Q11.20: |v| < 2^40 here, so the rounding shift by 10 neither clamps nor
 * leaves the int32 range (the saturation of the general form never acts). */
static q11_20_t q30_to_q20(int64_t v)
{
    return (q11_20_t)ot_asr_i64(v + 512, 10u);
}

/* f'(sigma) sdot and f''(sigma) sdot^2 + f'(sigma) sddot, one rounding each. |f1|, |f2| <= 12
 * (Q11.20) keep the sum below 2^56: the clamp of the general rounding never acts. */
static void chain(q11_20_t f1, q11_20_t f2, q11_20_t sd, q11_20_t sd2, q11_20_t sdd, q11_20_t *vel,
                  q11_20_t *acc)
{
    *vel = ot_mul_q20(f1, sd);
    *acc = ot_round_sat_nc_i32((int64_t)f2 * sd2 + (int64_t)f1 * sdd, 20u);
}

/* sigma(t) of Eq. (28)/(30) as a turn, with its rate and acceleration (rad/s, rad/s^2). */
static void sigma(const ot_traj_t *tr, int64_t tau, uq0_32_t *turn, q11_20_t *sd, q11_20_t *sdd)
{
    if ((tau < 0) || (tau > tr->t0_us)) {
        *turn = 0u; /* sigma = 0 before the start, 2 pi (one whole turn) after t0 */
        *sd = 0;
        *sdd = 0;
        return;
    }
    /* s = round(tau 2^30 / t0), Q2.30 in [0, 2^30]; the sum stays below 2^62. */
    const uint32_t s = (uint32_t)div_t0(tr, ((uint64_t)tau << 30) + (uint64_t)(tr->t0_us / 2));
    /* The roundings of s^2 / 2^27 and s c1 / 2^30 on non-negative values (s, c1 >= 0). */
    const uint32_t c1 = (uint32_t)tr->c1;
    if (2 * tau <= tr->t0_us) {
        /* sigma / 2 pi = 2 s^2 */
        *turn = (uq0_32_t)(((uint64_t)s * s + (1u << 26)) >> 27);
        *sd = (q11_20_t)(((uint64_t)s * c1 + (1u << 29)) >> 30);
        *sdd = tr->c2;
    } else {
        /* sigma / 2 pi = 1 - 2 (1 - s)^2 */
        const uint32_t w = (1u << 30) - s;
        *turn = 0u - (uq0_32_t)(((uint64_t)w * w + (1u << 26)) >> 27);
        *sd = (q11_20_t)(((uint64_t)w * c1 + (1u << 29)) >> 30);
        *sdd = -tr->c2;
    }
}

static ot_err_t eval_rose(const ot_traj_t *tr, int64_t tau, ot_traj_point_t *out)
{
    uq0_32_t turn;
    q11_20_t sd;
    q11_20_t sdd;
    q1_30_t s1, c1, s2, c2;
    sigma(tr, tau, &turn, &sd, &sdd);
    ot_sincos_turn_q30(turn, &s1, &c1);
    ot_sincos_turn_q30(turn * 2u, &s2, &c2);
    const int64_t one = (int64_t)1 << 30;
    /* x = 4 cos^2 + 2 cos = 2 + 2 cos 2s + 2 cos s;  y = 2 sin 2s + 2 sin s */
    const int64_t xp = -4 * (int64_t)s2 - 2 * (int64_t)s1;
    const int64_t yp = 4 * (int64_t)c2 + 2 * (int64_t)c1;
    const int64_t xpp = -8 * (int64_t)c2 - 2 * (int64_t)c1;
    const int64_t ypp = -8 * (int64_t)s2 - 2 * (int64_t)s1;
    const q11_20_t sd2 = ot_mul_q20(sd, sd);
    out->pose.x = q30_to_q20(2 * one + 2 * (int64_t)c2 + 2 * (int64_t)c1);
    out->pose.y = q30_to_q20(2 * (int64_t)s2 + 2 * (int64_t)s1);
    chain(q30_to_q20(xp), q30_to_q20(xpp), sd, sd2, sdd, &out->vel[0], &out->acc[0]);
    chain(q30_to_q20(yp), q30_to_q20(ypp), sd, sd2, sdd, &out->vel[1], &out->acc[1]);
    /* |x'|, |y'| <= 6, so Q3.28 holds them; x'^2 + y'^2 = 20 + 16 cos >= 4, never (0, 0). */
    out->pose.th = ot_atan2_q28((int32_t)ot_asr_i64(yp + 2, 2u), (int32_t)ot_asr_i64(xp + 2, 2u));
    /* Curvature in sigma: kappa = (9 + 6 cos)/(5 + 4 cos), dkappa/dsigma = 6 sin/(5 + 4 cos)^2.
     * The denominator 5 2^30 + 4 c1 is 4 d with d = 5 2^28 + c1 in [2^28, 9 2^28] (32 bits), and
     * the numerator (9 2^30 + 6 c1) 2^20 is 4 n: the rounded quotient of the two is that of n by
     * d, a division with a 32-bit divisor. */
    const uint32_t d = (uint32_t)(5 * (one >> 2) + c1);
    const uint64_t n = (uint64_t)(9 * one + 6 * (int64_t)c1) << 18;
    const int32_t kappa = (int32_t)((n + d / 2u) / d); /* < 3 2^20 + 1 */
    const uint32_t den20 = (d + 128u) >> 8;            /* round(4 d / 2^10), in [2^20, 9 2^20] */
    /* |dkappa| <= 6 2^20 + 1: an int32 */
    const int32_t dkappa =
        (int32_t)ot_div_round_i64(6 * (int64_t)s1 * ((int64_t)1 << 30), (int64_t)den20 * den20);
    out->vel[2] = ot_mul_q20(kappa, sd);
    out->acc[2] = ot_round_sat_nc_i32((int64_t)kappa * sdd + (int64_t)dkappa * sd2, 20u); /* < 2^56 */
    return OT_OK;
}

static ot_err_t eval_astroid(const ot_traj_t *tr, int64_t tau, ot_traj_point_t *out)
{
    uq0_32_t turn;
    q11_20_t sd;
    q11_20_t sdd;
    q1_30_t s1, c1, s3, c3;
    sigma(tr, tau, &turn, &sd, &sdd);
    ot_sincos_turn_q30(turn, &s1, &c1);
    ot_sincos_turn_q30(turn * 3u, &s3, &c3);
    /* 4 cos^3 = 3 cos + cos 3s, 4 sin^3 = 3 sin - sin 3s: no cubes of rounded values. */
    const q11_20_t sd2 = ot_mul_q20(sd, sd);
    out->pose.x = q30_to_q20(3 * (int64_t)c1 + c3);
    out->pose.y = q30_to_q20(3 * (int64_t)s1 - s3);
    chain(q30_to_q20(-3 * (int64_t)s1 - 3 * (int64_t)s3), q30_to_q20(-3 * (int64_t)c1 - 9 * (int64_t)c3), sd,
          sd2, sdd, &out->vel[0], &out->acc[0]);
    chain(q30_to_q20(3 * (int64_t)c1 - 3 * (int64_t)c3), q30_to_q20(-3 * (int64_t)s1 + 9 * (int64_t)s3), sd,
          sd2, sdd, &out->vel[1], &out->acc[1]);
    out->pose.th = HALF_PI_Q28;
    out->vel[2] = 0;
    out->acc[2] = 0;
    return OT_OK;
}

static ot_err_t eval_circle(const ot_traj_t *tr, int64_t tau, ot_traj_point_t *out)
{
    /* Radius 1 m about (0, 1) (docs/paper-errata.md, 11): phase = 2 pi tau / t0 - pi/2. */
    /* tau < 2^61: the remainder, then its share of the period, rounded (r 2^32 + t0/2 < 2^63). */
    const uint64_t t0 = (uint64_t)tr->t0_us;
    const uint64_t r = (tau > 0) ? (uint64_t)tau - div_t0(tr, (uint64_t)tau) * t0 : 0u;
    const uq0_32_t turn = (uq0_32_t)div_t0(tr, (r << 32) + t0 / 2u) - 0x40000000u;
    q1_30_t s;
    q1_30_t c;
    ot_sincos_turn_q30(turn, &s, &c);
    const q11_20_t w = (tau >= 0) ? tr->c1 : 0;
    const q11_20_t w2 = (tau >= 0) ? tr->c2 : 0;
    out->pose.x = q30_to_q20(c);
    out->pose.y = q30_to_q20((int64_t)s + ((int64_t)1 << 30));
    out->pose.th = 0;
    out->vel[0] = ot_sat_i64_i32(ot_rshift_round_i64(-(int64_t)w * s, 30u));
    out->vel[1] = ot_sat_i64_i32(ot_rshift_round_i64((int64_t)w * c, 30u));
    out->vel[2] = 0;
    out->acc[0] = ot_sat_i64_i32(ot_rshift_round_i64(-(int64_t)w2 * c, 30u));
    out->acc[1] = ot_sat_i64_i32(ot_rshift_round_i64(-(int64_t)w2 * s, 30u));
    out->acc[2] = 0;
    return OT_OK;
}

/* round(a * b / 2^40) for a Q40 rate b < 2^49, saturated. Scaling and overflow: b is split at
 * bit 20 so both partial products stay below 2^60. */
static q11_20_t mul_q20_rate_q40(q11_20_t a, int64_t b)
{
    const int64_t hi = (int64_t)a * ot_asr_i64(b, 20u);
    const int64_t lo = (int64_t)a * (b & 0xFFFFF);
    return ot_sat_i64_i32(ot_rshift_round_i64(hi + ot_rshift_round_i64(lo, 20u), 20u));
}

/* p(u), p'(u), p''(u) by Horner in Q11.20 with u in Q1.30. */
static void poly(const q11_20_t c[OT_PATH_COEFFS], int64_t u, q11_20_t *p, q11_20_t *dp, q11_20_t *ddp)
{
    int64_t a = c[5];
    int64_t d = ot_sat_i64_i32(5 * (int64_t)c[5]);
    int64_t dd = ot_sat_i64_i32(20 * (int64_t)c[5]);
    for (int j = 4; j >= 0; j--) {
        a = ot_sat_i64_i32(ot_rshift_round_i64(a * u, 30u) + c[j]);
        if (j >= 1) {
            d = ot_sat_i64_i32(ot_rshift_round_i64(d * u, 30u) + (int64_t)j * c[j]);
        }
        if (j >= 2) {
            dd = ot_sat_i64_i32(ot_rshift_round_i64(dd * u, 30u) + (int64_t)(j * (j - 1)) * c[j]);
        }
    }
    *p = (q11_20_t)a;
    *dp = (q11_20_t)d;
    *ddp = (q11_20_t)dd;
}

static ot_err_t eval_path(ot_traj_t *tr, int64_t tau, ot_traj_point_t *out)
{
    const ot_path_t *p = tr->path;
    const uint16_t last = (uint16_t)(p->n - 1u);
    int moving = 1;
    int64_t u;
    if (tau < 0) {
        tr->cursor = 0;
        u = 0;
        moving = 0;
    } else {
        while ((tr->cursor < last) && (tau >= p->begin_us[tr->cursor] + p->seg[tr->cursor].duration_us)) {
            tr->cursor++;
        }
        while ((tr->cursor > 0u) && (tau < p->begin_us[tr->cursor])) {
            tr->cursor--;
        }
        const int64_t local = tau - p->begin_us[tr->cursor];
        if (local >= (int64_t)p->seg[tr->cursor].duration_us) {
            u = (int64_t)1 << 30; /* past the end: rest at the last point */
            moving = 0;
        } else {
            u = ot_div_round_i64(local << 30, p->seg[tr->cursor].duration_us);
        }
    }
    const uint16_t k = tr->cursor;
    q11_20_t val[3];
    for (unsigned i = 0; i < 3u; i++) {
        q11_20_t dp;
        q11_20_t ddp;
        poly(p->seg[k].coeff[i], u, &val[i], &dp, &ddp);
        out->vel[i] = moving ? mul_q20_rate_q40(dp, p->inv_t_q40[k]) : 0;
        out->acc[i] = moving ? mul_q20_rate_q40(ddp, p->inv_t2_q40[k]) : 0;
    }
    out->pose.x = val[0];
    out->pose.y = val[1];
    out->pose.th = ot_turn_to_rad_q28(ot_rad_to_turn_i32(val[2], OT_Q20_FRAC));
    return OT_OK;
}

ot_err_t ot_traj_eval_q20(ot_traj_t *tr, int64_t t_us, ot_traj_point_t *out)
{
    OT_VERIFY_PTR(tr);
    OT_VERIFY_PTR(out);
    OT_VERIFY(tr->valid, OT_ERR_STATE);
    OT_VERIFY((t_us > -((int64_t)1 << 60)) && (t_us < ((int64_t)1 << 60)), OT_ERR_RANGE);
    const int64_t tau = t_us - tr->start_us;
    ot_err_t err;
    switch (tr->kind) {
    case OT_TRAJ_ROSE:
        err = eval_rose(tr, tau, out);
        break;
    case OT_TRAJ_ASTROID:
        err = eval_astroid(tr, tau, out);
        break;
    case OT_TRAJ_CIRCLE:
        err = eval_circle(tr, tau, out);
        break;
    case OT_TRAJ_PATH:
        OT_VERIFY((tr->path != 0) && (tr->path->n > 0u), OT_ERR_STATE);
        err = eval_path(tr, tau, out);
        break;
    default:
        return OT_ERR_ARG;
    }
    OT_VERIFY_OK(err);
    for (unsigned i = 0; i < 3u; i++) {
        OT_VERIFY(!ot_at_rail_i32(out->vel[i]) && !ot_at_rail_i32(out->acc[i]), OT_ERR_OVERFLOW);
    }
    return OT_OK;
}
