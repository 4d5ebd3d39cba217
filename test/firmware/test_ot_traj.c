/* test_ot_traj.c: trajectory set-up limits, the rose's start and end poses, circle periodicity,
 * path upload limits, and every kind against the evaluation it replaced, bit for bit.
 * (Derivatives over whole paths: test_fw_traj.py, against sympy.) */
#include <string.h>

#include "ot_test_util.h"
#include "ot_fixed.h"
#include "ot_traj.h"
#include "ot_trig.h"
#include "ot_verify.h"

#define S_US 1000000LL

/* The evaluation as it was before it was made cheaper: int64 roundings, libgcc's divisions,
 * verbatim but for the names; the sines, cosines and atan2 are the library's (each tested
 * against its former formula). */
static int64_t ref_asr_i64(int64_t x, unsigned s)
{
    return (x < 0) ? ~(~x >> s) : (x >> s);
}

static int64_t ref_rshift_round_i64(int64_t x, unsigned s)
{
    const int64_t half = (int64_t)1 << (s - 1u);
    if (x > INT64_MAX - half) {
        x = INT64_MAX - half;
    }
    return ref_asr_i64(x + half, s);
}

static int32_t ref_sat(int64_t x)
{
    return (x > INT32_MAX) ? INT32_MAX : ((x < INT32_MIN) ? INT32_MIN : (int32_t)x);
}

static int64_t ref_div_round_i64(int64_t num, int64_t den)
{
    const int neg = (num < 0);
    const int64_t mag = neg ? -num : num;
    const int64_t q = (mag + den / 2) / den;
    return neg ? -q : q;
}

static q11_20_t ref_mul_q20(q11_20_t a, q11_20_t b)
{
    return ref_sat(ref_rshift_round_i64((int64_t)a * b, 20u));
}

#define US_PER_S    ((int64_t)1000000)
#define HALF_PI_Q28 ((q3_28_t)421657428)

/* Q1.30-scaled int64 -> Q11.20. */
static q11_20_t ref_q30_to_q20(int64_t v)
{
    return ref_sat(ref_rshift_round_i64(v, 10u));
}

/* f'(ref_sigma) sdot and f''(ref_sigma) sdot^2 + f'(ref_sigma) sddot, one rounding each. */
static void ref_chain(q11_20_t f1, q11_20_t f2, q11_20_t sd, q11_20_t sd2, q11_20_t sdd, q11_20_t *vel,
                      q11_20_t *acc)
{
    *vel = ref_mul_q20(f1, sd);
    *acc = ref_sat(ref_rshift_round_i64((int64_t)f2 * sd2 + (int64_t)f1 * sdd, 20u));
}

/* ref_sigma(t) of Eq. (28)/(30) as a turn, with its rate and acceleration (rad/s, rad/s^2). */
static void ref_sigma(const ot_traj_t *tr, int64_t tau, uq0_32_t *turn, q11_20_t *sd, q11_20_t *sdd)
{
    if ((tau < 0) || (tau > tr->t0_us)) {
        *turn = 0u; /* ref_sigma = 0 before the start, 2 pi (one whole turn) after t0 */
        *sd = 0;
        *sdd = 0;
        return;
    }
    const int64_t s = ref_div_round_i64(tau << 30, tr->t0_us); /* Q2.30, in [0, 1] */
    if (2 * tau <= tr->t0_us) {
        /* ref_sigma / 2 pi = 2 s^2 */
        *turn = (uq0_32_t)ref_rshift_round_i64(s * s, 27u);
        *sd = (q11_20_t)ref_rshift_round_i64(s * tr->c1, 30u);
        *sdd = tr->c2;
    } else {
        /* ref_sigma / 2 pi = 1 - 2 (1 - s)^2 */
        const int64_t w = ((int64_t)1 << 30) - s;
        *turn = 0u - (uq0_32_t)ref_rshift_round_i64(w * w, 27u);
        *sd = (q11_20_t)ref_rshift_round_i64(w * tr->c1, 30u);
        *sdd = -tr->c2;
    }
}

static ot_err_t ref_eval_rose(const ot_traj_t *tr, int64_t tau, ot_traj_point_t *out)
{
    uq0_32_t turn;
    q11_20_t sd;
    q11_20_t sdd;
    q1_30_t s1, c1, s2, c2;
    ref_sigma(tr, tau, &turn, &sd, &sdd);
    ot_sincos_turn_q30(turn, &s1, &c1);
    ot_sincos_turn_q30(turn * 2u, &s2, &c2);
    const int64_t one = (int64_t)1 << 30;
    /* x = 4 cos^2 + 2 cos = 2 + 2 cos 2s + 2 cos s;  y = 2 sin 2s + 2 sin s */
    const int64_t xp = -4 * (int64_t)s2 - 2 * (int64_t)s1;
    const int64_t yp = 4 * (int64_t)c2 + 2 * (int64_t)c1;
    const int64_t xpp = -8 * (int64_t)c2 - 2 * (int64_t)c1;
    const int64_t ypp = -8 * (int64_t)s2 - 2 * (int64_t)s1;
    const q11_20_t sd2 = ref_mul_q20(sd, sd);
    out->pose.x = ref_q30_to_q20(2 * one + 2 * (int64_t)c2 + 2 * (int64_t)c1);
    out->pose.y = ref_q30_to_q20(2 * (int64_t)s2 + 2 * (int64_t)s1);
    ref_chain(ref_q30_to_q20(xp), ref_q30_to_q20(xpp), sd, sd2, sdd, &out->vel[0], &out->acc[0]);
    ref_chain(ref_q30_to_q20(yp), ref_q30_to_q20(ypp), sd, sd2, sdd, &out->vel[1], &out->acc[1]);
    /* |x'|, |y'| <= 6, so Q3.28 holds them; x'^2 + y'^2 = 20 + 16 cos >= 4, never (0, 0). */
    out->pose.th = ot_atan2_q28((int32_t)ref_rshift_round_i64(yp, 2u), (int32_t)ref_rshift_round_i64(xp, 2u));
    /* Curvature in ref_sigma: kappa = (9 + 6 cos)/(5 + 4 cos), dkappa/dsigma = 6 sin/(5 + 4 cos)^2. */
    const int64_t den30 = 5 * one + 4 * (int64_t)c1; /* in [2^30, 9 * 2^30] */
    const int64_t kappa = ref_div_round_i64((9 * one + 6 * (int64_t)c1) * ((int64_t)1 << 20), den30);
    const int64_t den20 = ref_rshift_round_i64(den30, 10u);
    const int64_t dkappa = ref_div_round_i64(6 * (int64_t)s1 * ((int64_t)1 << 30), den20 * den20);
    out->vel[2] = ref_sat(ref_rshift_round_i64(kappa * sd, 20u));
    out->acc[2] = ref_sat(ref_rshift_round_i64(kappa * sdd + dkappa * sd2, 20u));
    return OT_OK;
}

static ot_err_t ref_eval_astroid(const ot_traj_t *tr, int64_t tau, ot_traj_point_t *out)
{
    uq0_32_t turn;
    q11_20_t sd;
    q11_20_t sdd;
    q1_30_t s1, c1, s3, c3;
    ref_sigma(tr, tau, &turn, &sd, &sdd);
    ot_sincos_turn_q30(turn, &s1, &c1);
    ot_sincos_turn_q30(turn * 3u, &s3, &c3);
    /* 4 cos^3 = 3 cos + cos 3s, 4 sin^3 = 3 sin - sin 3s: no cubes of rounded values. */
    const q11_20_t sd2 = ref_mul_q20(sd, sd);
    out->pose.x = ref_q30_to_q20(3 * (int64_t)c1 + c3);
    out->pose.y = ref_q30_to_q20(3 * (int64_t)s1 - s3);
    ref_chain(ref_q30_to_q20(-3 * (int64_t)s1 - 3 * (int64_t)s3),
              ref_q30_to_q20(-3 * (int64_t)c1 - 9 * (int64_t)c3), sd, sd2, sdd, &out->vel[0], &out->acc[0]);
    ref_chain(ref_q30_to_q20(3 * (int64_t)c1 - 3 * (int64_t)c3),
              ref_q30_to_q20(-3 * (int64_t)s1 + 9 * (int64_t)s3), sd, sd2, sdd, &out->vel[1], &out->acc[1]);
    out->pose.th = HALF_PI_Q28;
    out->vel[2] = 0;
    out->acc[2] = 0;
    return OT_OK;
}

static ot_err_t ref_eval_circle(const ot_traj_t *tr, int64_t tau, ot_traj_point_t *out)
{
    /* Radius 1 m about (0, 1) (docs/paper-errata.md, 11): phase = 2 pi tau / t0 - pi/2. */
    const int64_t r = (tau > 0) ? (tau % tr->t0_us) : 0;
    const uq0_32_t turn = (uq0_32_t)ref_div_round_i64(r << 32, tr->t0_us) - 0x40000000u;
    q1_30_t s;
    q1_30_t c;
    ot_sincos_turn_q30(turn, &s, &c);
    const q11_20_t w = (tau >= 0) ? tr->c1 : 0;
    const q11_20_t w2 = (tau >= 0) ? tr->c2 : 0;
    out->pose.x = ref_q30_to_q20(c);
    out->pose.y = ref_q30_to_q20((int64_t)s + ((int64_t)1 << 30));
    out->pose.th = 0;
    out->vel[0] = ref_sat(ref_rshift_round_i64(-(int64_t)w * s, 30u));
    out->vel[1] = ref_sat(ref_rshift_round_i64((int64_t)w * c, 30u));
    out->vel[2] = 0;
    out->acc[0] = ref_sat(ref_rshift_round_i64(-(int64_t)w2 * c, 30u));
    out->acc[1] = ref_sat(ref_rshift_round_i64(-(int64_t)w2 * s, 30u));
    out->acc[2] = 0;
    return OT_OK;
}

/* round(a * b / 2^40) for a Q40 rate b < 2^49, saturated. Scaling and overflow: b is split at
 * bit 20 so both partial products stay below 2^60. */
static q11_20_t ref_mul_q20_rate_q40(q11_20_t a, int64_t b)
{
    const int64_t hi = (int64_t)a * ref_asr_i64(b, 20u);
    const int64_t lo = (int64_t)a * (b & 0xFFFFF);
    return ref_sat(ref_rshift_round_i64(hi + ref_rshift_round_i64(lo, 20u), 20u));
}

/* p(u), p'(u), p''(u) by Horner in Q11.20 with u in Q1.30. */
static void ref_poly(const q11_20_t c[OT_PATH_COEFFS], int64_t u, q11_20_t *p, q11_20_t *dp, q11_20_t *ddp)
{
    int64_t a = c[5];
    int64_t d = ref_sat(5 * (int64_t)c[5]);
    int64_t dd = ref_sat(20 * (int64_t)c[5]);
    for (int j = 4; j >= 0; j--) {
        a = ref_sat(ref_rshift_round_i64(a * u, 30u) + c[j]);
        if (j >= 1) {
            d = ref_sat(ref_rshift_round_i64(d * u, 30u) + (int64_t)j * c[j]);
        }
        if (j >= 2) {
            dd = ref_sat(ref_rshift_round_i64(dd * u, 30u) + (int64_t)(j * (j - 1)) * c[j]);
        }
    }
    *p = (q11_20_t)a;
    *dp = (q11_20_t)d;
    *ddp = (q11_20_t)dd;
}

static ot_err_t ref_eval_path(ot_traj_t *tr, int64_t tau, ot_traj_point_t *out)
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
            u = ref_div_round_i64(local << 30, p->seg[tr->cursor].duration_us);
        }
    }
    const uint16_t k = tr->cursor;
    q11_20_t val[3];
    for (unsigned i = 0; i < 3u; i++) {
        q11_20_t dp;
        q11_20_t ddp;
        ref_poly(p->seg[k].coeff[i], u, &val[i], &dp, &ddp);
        out->vel[i] = moving ? ref_mul_q20_rate_q40(dp, p->inv_t_q40[k]) : 0;
        out->acc[i] = moving ? ref_mul_q20_rate_q40(ddp, p->inv_t2_q40[k]) : 0;
    }
    out->pose.x = val[0];
    out->pose.y = val[1];
    out->pose.th = ot_turn_to_rad_q28(ot_rad_to_turn_i32(val[2], OT_Q20_FRAC));
    return OT_OK;
}

static ot_err_t ref_traj_eval_q20(ot_traj_t *tr, int64_t t_us, ot_traj_point_t *out)
{
    OT_VERIFY_PTR(tr);
    OT_VERIFY_PTR(out);
    OT_VERIFY(tr->valid, OT_ERR_STATE);
    OT_VERIFY((t_us > -((int64_t)1 << 60)) && (t_us < ((int64_t)1 << 60)), OT_ERR_RANGE);
    const int64_t tau = t_us - tr->start_us;
    ot_err_t err;
    switch (tr->kind) {
    case OT_TRAJ_ROSE:
        err = ref_eval_rose(tr, tau, out);
        break;
    case OT_TRAJ_ASTROID:
        err = ref_eval_astroid(tr, tau, out);
        break;
    case OT_TRAJ_CIRCLE:
        err = ref_eval_circle(tr, tau, out);
        break;
    case OT_TRAJ_PATH:
        OT_VERIFY((tr->path != 0) && (tr->path->n > 0u), OT_ERR_STATE);
        err = ref_eval_path(tr, tau, out);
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

/* An evaluation time around the trajectory's span: mostly inside, now and then before the
 * start, after the end, at the edges, or far out. */
static int64_t rand_time(uint64_t *rng, int64_t start, int64_t t0)
{
    const uint64_t r = t_rand_u64(rng);
    switch (r % 8u) {
    case 0:
        return start - (int64_t)((r >> 8) % (uint64_t)(3 * t0));
    case 1:
        return start + t0 + (int64_t)((r >> 8) % (uint64_t)(3 * t0));
    case 2:
        return start + (int64_t)((r >> 8) % 5u) - 2 + (((r >> 20) & 1u) ? t0 : 0)
               + (((r >> 21) & 1u) ? t0 / 2 : 0);
    case 3:
        return ((r >> 8) & 1u) ? ((int64_t)1 << 60) - 1 - (int64_t)((r >> 9) % 1000u)
                               : -((int64_t)1 << 60) + 1 + (int64_t)((r >> 9) % 1000u);
    default:
        return start + (int64_t)((r >> 8) % (uint64_t)t0);
    }
}

static void test_eval_matches_reference(void **state)
{
    (void)state;
    static ot_path_t path;
    uint64_t rng = 31;
    unsigned bad = 0;
    const ot_traj_kind_t kinds[4] = { OT_TRAJ_ROSE, OT_TRAJ_ASTROID, OT_TRAJ_CIRCLE, OT_TRAJ_PATH };
    for (unsigned run = 0; run < 800u; run++) {
        const ot_traj_kind_t kind = kinds[run % 4u];
        /* t0 anywhere in [1 s, 2^31 us), its ends and the bench's values now and then. */
        const int64_t t0s[5] = { 150000000, 40000000, S_US, (1LL << 31) - 1, 279600000 };
        const int64_t t0 = (run % 3u == 0u)
                               ? t0s[(run / 3u) % 5u]
                               : S_US + (int64_t)(t_rand_u64(&rng) % (uint64_t)((1LL << 31) - S_US));
        const int64_t start = (run % 5u == 0u) ? 0 : (int64_t)(t_rand_u64(&rng) % (1ull << 62)) - (1LL << 61);
        if (kind == OT_TRAJ_PATH) {
            ot_path_clear(&path);
            const unsigned n = 1u + (unsigned)(t_rand_u64(&rng) % OT_PATH_MAX_SEGMENTS);
            for (unsigned k = 0; k < n; k++) {
                ot_path_segment_t seg;
                seg.duration_us = OT_PATH_MIN_DURATION_US + (uint32_t)(t_rand_u64(&rng) % 5000000u);
                for (unsigned i = 0; i < 3u; i++) {
                    for (unsigned j = 0; j < OT_PATH_COEFFS; j++) {
                        seg.coeff[i][j] = (q11_20_t)(t_rand_u64(&rng) % (20u << 20)) - (10 << 20);
                    }
                }
                assert_int_equal(ot_path_append(&path, &seg), OT_OK);
            }
        }
        ot_traj_t a;
        if (ot_traj_init(&a, kind, t0, ((start > -(1LL << 60)) && (start < (1LL << 60))) ? start : 0, &path)
            != OT_OK) {
            bad++;
            continue;
        }
        ot_traj_t b = a;
        const int64_t span =
            (kind == OT_TRAJ_PATH) ? path.begin_us[path.n - 1u] + path.seg[path.n - 1u].duration_us : t0;
        for (unsigned k = 0; k < 2000u; k++) {
            const int64_t t = rand_time(&rng, a.start_us, span);
            ot_traj_point_t pa;
            ot_traj_point_t pb;
            memset(&pa, 0x5A, sizeof pa);
            memset(&pb, 0x5A, sizeof pb);
            const ot_err_t ea = ot_traj_eval_q20(&a, t, &pa);
            const ot_err_t eb = ref_traj_eval_q20(&b, t, &pb);
            if ((ea != eb) || (memcmp(&pa, &pb, sizeof pa) != 0) || (a.cursor != b.cursor)) {
                if (bad++ < 5u) {
                    print_error(
                        "kind %d t0 %lld start %lld t %lld: err %d/%d x %d/%d th %d/%d v2 %d/%d a2 %d/%d\n",
                        (int)kind, (long long)t0, (long long)a.start_us, (long long)t, ea, eb, pa.pose.x,
                        pb.pose.x, pa.pose.th, pb.pose.th, pa.vel[2], pb.vel[2], pa.acc[2], pb.acc[2]);
                }
            }
        }
    }
    assert_int_equal(bad, 0);
}

/* The rose's curvature divides by 5 2^30 + 4 c1 = 4 d (d < 2^32) instead of the 34-bit sum: the
 * rounded quotient and the rounded denominator of dkappa against the int64 formulas, over the
 * whole range of c1 in steps of 61 and at both ends (an exhaustive run over all 2^31 + 1 values
 * found no difference either). */
static void test_rose_curvature_identity(void **state)
{
    (void)state;
    const int64_t one = (int64_t)1 << 30;
    unsigned bad = 0;
    for (int64_t c = -one; c <= one; c += ((c < -one + 4) || (c > one - 66)) ? 1 : 61) {
        const int32_t c1 = (int32_t)c;
        const int64_t den30 = 5 * one + 4 * (int64_t)c1;
        const int64_t k_old = ref_div_round_i64((9 * one + 6 * (int64_t)c1) * ((int64_t)1 << 20), den30);
        const uint32_t d = (uint32_t)(5 * (one >> 2) + c1);
        const uint64_t n = (uint64_t)(9 * one + 6 * (int64_t)c1) << 18;
        bad +=
            (k_old != (int64_t)((n + d / 2u) / d)) || (ref_rshift_round_i64(den30, 10u) != ((d + 128u) >> 8));
    }
    assert_int_equal(bad, 0);
}

static void test_init_limits(void **state)
{
    (void)state;
    ot_traj_t tr;
    ot_path_t path;
    ot_path_clear(&path);
    assert_int_equal(ot_traj_init(NULL, OT_TRAJ_ROSE, 150 * S_US, 0, NULL), OT_ERR_ARG);
    assert_int_equal(ot_traj_init(&tr, (ot_traj_kind_t)7, 150 * S_US, 0, NULL), OT_ERR_ARG);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ROSE, S_US - 1, 0, NULL), OT_ERR_RANGE);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ROSE, S_US, 0, NULL), OT_OK);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ASTROID, (1LL << 31) - 1, 0, NULL), OT_OK);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ASTROID, 1LL << 31, 0, NULL), OT_ERR_RANGE);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_CIRCLE, 0, 0, NULL), OT_ERR_RANGE);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_PATH, 0, 0, NULL), OT_ERR_ARG);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_PATH, 0, 0, &path), OT_ERR_STATE);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ROSE, 150 * S_US, 1LL << 61, NULL), OT_ERR_RANGE);
    /* A failed set-up leaves nothing to evaluate (and nothing to divide by zero). */
    ot_traj_point_t p;
    assert_int_equal(ot_traj_eval_q20(&tr, 0, &p), OT_ERR_STATE);
    static ot_traj_t zeroed;
    assert_int_equal(ot_traj_eval_q20(&zeroed, 0, &p), OT_ERR_STATE);
}

static void test_rose_ends(void **state)
{
    (void)state;
    ot_traj_t tr;
    ot_traj_point_t p;
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ROSE, 150 * S_US, 3 * S_US, NULL), OT_OK);
    /* sigma = 0: x = 4 + 2 = 6, y = 0; heading along y' = 6 > 0, x' = 0: +pi/2. */
    assert_int_equal(ot_traj_eval_q20(&tr, 3 * S_US, &p), OT_OK);
    assert_true(fabs(t_q20(p.pose.x) - 6.0) < 2e-6 && fabs(t_q20(p.pose.y)) < 2e-6);
    assert_true(fabs(t_q28(p.pose.th) - T_PI / 2) < 2e-8);
    assert_int_equal(p.vel[0], 0);
    assert_int_equal(p.vel[1], 0);
    /* sigma_ddot = 8 pi / t0^2 at the start: y'' = y' sigma_ddot = 6 * 8 pi / 150^2. */
    assert_true(fabs(t_q20(p.acc[1]) - 6.0 * 8.0 * T_PI / 22500.0) < 1e-5);
    /* Long before and long after: at rest at the same point of the closed curve. */
    ot_traj_point_t q;
    assert_int_equal(ot_traj_eval_q20(&tr, -1000 * S_US, &q), OT_OK);
    assert_true(abs(q.pose.x - p.pose.x) <= 1 && q.acc[1] == 0);
    assert_int_equal(ot_traj_eval_q20(&tr, 1000 * S_US, &q), OT_OK);
    assert_true(abs(q.pose.x - p.pose.x) <= 2 && q.vel[0] == 0 && q.acc[0] == 0);
    /* Half way, sigma = pi: x = 4 - 2 = 2, y = 0, full speed sigma_dot = 4 pi / t0. */
    assert_int_equal(ot_traj_eval_q20(&tr, 78 * S_US, &q), OT_OK);
    assert_true(fabs(t_q20(q.pose.x) - 2.0) < 2e-6);
    /* speed |X'| sigma_dot with |X'|^2 = 20 + 16 cos(pi) = 4. */
    const double speed = hypot(t_q20(q.vel[0]), t_q20(q.vel[1]));
    assert_true(fabs(speed - 2.0 * 4.0 * T_PI / 150.0) < 1e-5);
}

static void test_circle_repeats(void **state)
{
    (void)state;
    ot_traj_t tr;
    ot_traj_point_t a;
    ot_traj_point_t b;
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_CIRCLE, 40 * S_US, 0, NULL), OT_OK);
    assert_int_equal(ot_traj_eval_q20(&tr, 7 * S_US + 123, &a), OT_OK);
    assert_int_equal(ot_traj_eval_q20(&tr, 1207 * S_US + 123, &b), OT_OK); /* 30 periods later */
    assert_true(abs(a.pose.x - b.pose.x) <= 1 && abs(a.pose.y - b.pose.y) <= 1);
    assert_true(abs(a.vel[0] - b.vel[0]) <= 1 && abs(a.acc[1] - b.acc[1]) <= 1);
    /* Quarter period: phase 0, the point (1, 1), moving in +y at 0.05 pi m/s. */
    assert_int_equal(ot_traj_eval_q20(&tr, 10 * S_US, &a), OT_OK);
    assert_true(fabs(t_q20(a.pose.x) - 1.0) < 2e-6 && fabs(t_q20(a.pose.y) - 1.0) < 2e-6);
    assert_true(fabs(t_q20(a.vel[1]) - 0.05 * T_PI) < 2e-6);
}

static void test_path_upload_limits(void **state)
{
    (void)state;
    static ot_path_t path;
    ot_path_segment_t seg = { 0 };
    ot_path_clear(&path);
    seg.duration_us = OT_PATH_MIN_DURATION_US - 1u;
    assert_int_equal(ot_path_append(&path, &seg), OT_ERR_RANGE);
    seg.duration_us = 0x80000000u;
    assert_int_equal(ot_path_append(&path, &seg), OT_ERR_RANGE);
    seg.duration_us = OT_PATH_MIN_DURATION_US;
    /* A line x = u from 0 to 1 m over each segment, offset per segment. */
    for (unsigned k = 0; k < OT_PATH_MAX_SEGMENTS; k++) {
        seg.coeff[0][0] = t_to_q20((double)k);
        seg.coeff[0][1] = t_to_q20(1.0);
        assert_int_equal(ot_path_append(&path, &seg), OT_OK);
    }
    assert_int_equal(ot_path_append(&path, &seg), OT_ERR_RANGE); /* full */
    ot_traj_t tr;
    ot_traj_point_t p;
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_PATH, 0, 0, &path), OT_OK);
    /* Middle of segment 5: x = 5.5, speed 1 m / 50 ms = 20 m/s. */
    assert_int_equal(ot_traj_eval_q20(&tr, 5 * 50000 + 25000, &p), OT_OK);
    assert_true(fabs(t_q20(p.pose.x) - 5.5) < 2e-6);
    assert_true(fabs(t_q20(p.vel[0]) - 20.0) < 1e-5);
    /* Going back in time finds the earlier segment again. */
    assert_int_equal(ot_traj_eval_q20(&tr, 1 * 50000 + 10000, &p), OT_OK);
    assert_true(fabs(t_q20(p.pose.x) - 1.2) < 2e-6);
    /* After the end: rest at the last point. */
    assert_int_equal(ot_traj_eval_q20(&tr, 1000 * S_US, &p), OT_OK);
    assert_true(fabs(t_q20(p.pose.x) - (double)OT_PATH_MAX_SEGMENTS) < 2e-6);
    assert_int_equal(p.vel[0], 0);
}

static void test_path_overflow_is_reported(void **state)
{
    (void)state;
    static ot_path_t path;
    ot_path_segment_t seg = { 0 };
    ot_path_clear(&path);
    seg.duration_us = OT_PATH_MIN_DURATION_US;
    seg.coeff[1][5] = INT32_MAX; /* y'' = 20 * 2048 / 0.05^2: beyond Q11.20 */
    assert_int_equal(ot_path_append(&path, &seg), OT_OK);
    ot_traj_t tr;
    ot_traj_point_t p;
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_PATH, 0, 0, &path), OT_OK);
    assert_int_equal(ot_traj_eval_q20(&tr, 40000, &p), OT_ERR_OVERFLOW);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_limits),
        cmocka_unit_test(test_rose_ends),
        cmocka_unit_test(test_circle_repeats),
        cmocka_unit_test(test_path_upload_limits),
        cmocka_unit_test(test_path_overflow_is_reported),
        cmocka_unit_test(test_eval_matches_reference),
        cmocka_unit_test(test_rose_curvature_identity),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
