/* test_ot_trig.c: sine/cosine and atan2 against libm, and angle wrapping at +-pi; the fast
 * sine/cosine and atan2 against the formulas they replaced, bit for bit. */
#include "ot_test_util.h"
#include "ot_trig.h"

#define LSB30 (1.0 / 1073741824.0)

/* The reference formulas: the original int64 code, with its own copies of the rounding
 * helpers so that a change to ot_fixed.h cannot move the reference with the code under test. */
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

static void ref_sincos_turn_q30(uq0_32_t turn, q1_30_t *s, q1_30_t *c)
{
    const uint32_t quadrant = turn >> 30;
    const uint32_t within = turn & 0x3FFFFFFFu;
    const uint32_t idx = within >> 23;
    const uint32_t rest = within & 0x7FFFFFu;
    const int64_t d = ref_rshift_round_i64((int64_t)rest * OT_HALF_PI_Q30, 30u);
    const int64_t d2 = ref_rshift_round_i64(d * d, 30u);
    const int64_t d3 = ref_rshift_round_i64(d2 * d, 30u);
    const int64_t d4 = ref_rshift_round_i64(d2 * d2, 30u);
    const int64_t cd = ((int64_t)1 << 30) - ref_rshift_round_i64(d2, 1u) + (d4 + 12) / 24;
    const int64_t sd = d - (d3 + 3) / 6;
    const int64_t ts = ot_sin_table_q30[idx];
    const int64_t tc = ot_sin_table_q30[OT_SIN_SEGMENTS - idx];
    const q1_30_t sa = (q1_30_t)ref_rshift_round_i64(ts * cd + tc * sd, 30u);
    const q1_30_t ca = (q1_30_t)ref_rshift_round_i64(tc * cd - ts * sd, 30u);
    switch (quadrant) {
    case 0u:
        *s = sa;
        *c = ca;
        break;
    case 1u:
        *s = ca;
        *c = -sa;
        break;
    case 2u:
        *s = -sa;
        *c = -ca;
        break;
    default:
        *s = -ca;
        *c = sa;
        break;
    }
}

static q3_28_t ref_atan2_q28(int32_t y, int32_t x)
{
    if ((x == 0) && (y == 0)) {
        return 0;
    }
    int64_t xx = x;
    int64_t yy = y;
    int64_t offset = 0;
    if (xx < 0) {
        xx = -xx;
        yy = -yy;
        offset = (y >= 0) ? OT_PI_Q28 : -(int64_t)OT_PI_Q28;
    }
    const int64_t ay = (yy < 0) ? -yy : yy;
    int64_t m = (xx > ay) ? xx : ay;
    unsigned shift = 0;
    for (unsigned step = 16u; step > 0u; step >>= 1) {
        if (m < ((int64_t)1 << (31u - step))) {
            m <<= step;
            shift += step;
        }
    }
    xx *= (int64_t)1 << shift;
    yy *= (int64_t)1 << shift;
    int32_t z = 0;
    for (unsigned i = 0; i < OT_ATAN_STEPS; i++) {
        const int64_t dx = ref_asr_i64(yy, i);
        const int64_t dy = ref_asr_i64(xx, i);
        if (yy > 0) {
            xx += dx;
            yy -= dy;
            z += ot_atan_table_q30[i];
        } else {
            xx -= dx;
            yy += dy;
            z -= ot_atan_table_q30[i];
        }
    }
    const int64_t r = ref_rshift_round_i64(z, 2u) + offset;
    return (q3_28_t)((r >= OT_PI_Q28) ? r - 2 * (int64_t)OT_PI_Q28 : r);
}

static unsigned g_sincos_mismatches;
static void sincos_same(uq0_32_t t)
{
    q1_30_t s;
    q1_30_t c;
    q1_30_t rs;
    q1_30_t rc;
    ot_sincos_turn_q30(t, &s, &c);
    ref_sincos_turn_q30(t, &rs, &rc);
    if ((s != rs) || (c != rc)) {
        if (g_sincos_mismatches++ < 5u) {
            print_error("turn 0x%08x: %d %d, reference %d %d\n", t, s, c, rs, rc);
        }
    }
}

static void test_sincos_matches_reference(void **state)
{
    (void)state;
    g_sincos_mismatches = 0;
    /* Every residual within a segment (the 23 low bits, which alone feed the polynomial),
     * twice, each time on a different segment and quadrant, so the combination with the table
     * sees every segment too. */
    for (uint32_t rest = 0; rest < (1u << 23); rest++) {
        const uint32_t seg = (rest * 37u + (rest >> 7)) & 0x1FFu;
        sincos_same((seg << 23) | rest);
        sincos_same((((seg + 0x155u) & 0x1FFu) << 23) | rest);
    }
    /* Every segment of every quadrant at the residual's ends and at random residuals. */
    uint64_t rng = 0x5EED5EEDull;
    for (uint32_t seg = 0; seg < 512u; seg++) {
        const uint32_t ends[4] = { 0u, 1u, 0x400000u, 0x7FFFFFu };
        for (unsigned e = 0; e < 4u; e++) {
            sincos_same((seg << 23) | ends[e]);
        }
        for (unsigned k = 0; k < 256u; k++) {
            sincos_same((seg << 23) | ((uint32_t)t_rand_u64(&rng) & 0x7FFFFFu));
        }
    }
    for (unsigned k = 0; k < (1u << 22); k++) {
        sincos_same((uq0_32_t)t_rand_u64(&rng));
    }
    assert_int_equal(g_sincos_mismatches, 0);
}

static unsigned g_atan2_mismatches;
static void atan2_same(int32_t y, int32_t x)
{
    const q3_28_t a = ot_atan2_q28(y, x);
    const q3_28_t r = ref_atan2_q28(y, x);
    if (a != r) {
        if (g_atan2_mismatches++ < 5u) {
            print_error("atan2(%d, %d): %d, reference %d\n", y, x, a, r);
        }
    }
}

/* A value of `bits` random bits with random sign, or one of the int32 extremes. */
static int32_t rand_magnitude(uint64_t *rng, unsigned bits)
{
    const uint64_t r = t_rand_u64(rng);
    const int64_t v = (bits >= 32u) ? (int64_t)(int32_t)(uint32_t)r : (int64_t)(r & ((1ull << bits) - 1u));
    return (int32_t)(((r >> 40) & 1u) ? -v : v);
}

static void test_atan2_matches_reference(void **state)
{
    (void)state;
    g_atan2_mismatches = 0;
    /* Every pair in a small square, where normalisation shifts most. */
    for (int32_t y = -96; y <= 96; y++) {
        for (int32_t x = -96; x <= 96; x++) {
            atan2_same(y, x);
        }
    }
    /* The int32 extremes and their neighbours against each other and against small values,
     * where x grows most (both near 2^31) and where y reaches +-2^31 (INT32_MIN negated). */
    const int32_t edge[] = { INT32_MIN,
                             INT32_MIN + 1,
                             INT32_MIN + 2,
                             -(1 << 30) - 1,
                             -(1 << 30),
                             -(1 << 30) + 1,
                             -3,
                             -2,
                             -1,
                             0,
                             1,
                             2,
                             3,
                             (1 << 30) - 1,
                             1 << 30,
                             (1 << 30) + 1,
                             INT32_MAX - 2,
                             INT32_MAX - 1,
                             INT32_MAX };
    const unsigned n_edge = sizeof edge / sizeof edge[0];
    for (unsigned i = 0; i < n_edge; i++) {
        for (unsigned j = 0; j < n_edge; j++) {
            atan2_same(edge[i], edge[j]);
        }
    }
    uint64_t rng = 0xA7A2ull;
    for (unsigned i = 0; i < n_edge; i++) {
        for (unsigned k = 0; k < 4096u; k++) {
            const int32_t v = rand_magnitude(&rng, 1u + (unsigned)(k % 32u));
            atan2_same(edge[i], v);
            atan2_same(v, edge[i]);
        }
    }
    /* Both components near the int32 rails, every sign. */
    for (unsigned k = 0; k < (1u << 18); k++) {
        const uint64_t r = t_rand_u64(&rng);
        const int32_t a = INT32_MAX - (int32_t)(r & 0xFFFFFu);
        const int32_t b = INT32_MAX - (int32_t)((r >> 20) & 0xFFFFFFu);
        atan2_same(((r >> 44) & 1u) ? a : -a - (int32_t)((r >> 45) & 1u),
                   ((r >> 46) & 1u) ? b : -b - (int32_t)((r >> 47) & 1u));
    }
    /* Random pairs, each component of its own random width. */
    for (unsigned k = 0; k < (1u << 22); k++) {
        const unsigned by = 1u + (unsigned)(t_rand_u64(&rng) % 32u);
        const unsigned bx = 1u + (unsigned)(t_rand_u64(&rng) % 32u);
        atan2_same(rand_magnitude(&rng, by), rand_magnitude(&rng, bx));
    }
    for (unsigned k = 0; k < (1u << 22); k++) {
        const uint64_t r = t_rand_u64(&rng);
        atan2_same((int32_t)(uint32_t)r, (int32_t)(uint32_t)(r >> 32));
    }
    assert_int_equal(g_atan2_mismatches, 0);
}

/* The radian and turn conversions against the formulas they replaced (int64 roundings with the
 * clamp): every format at every 4099th angle and the ends, every 61st turn and the ends. */
static uq0_32_t ref_rad_to_turn_i32(int32_t theta, unsigned frac)
{
    return (uq0_32_t)ref_rshift_round_i64((int64_t)theta * 1367130551, frac + 1u);
}

static q3_28_t ref_turn_to_rad_q28(uq0_32_t turn)
{
    const int64_t s = (int64_t)turn - (((turn >> 31) != 0u) ? ((int64_t)1 << 32) : 0);
    return (q3_28_t)ref_rshift_round_i64(s * 1686629713, 32u);
}

static void test_turn_conversions_match_reference(void **state)
{
    (void)state;
    unsigned bad = 0;
    for (unsigned frac = 0; frac <= 30u; frac++) {
        for (int64_t t = INT32_MIN; t <= INT32_MAX;
             t += ((t < INT32_MIN + 8) || (t > INT32_MAX - 4106)) ? 1 : 4099) {
            bad += ot_rad_to_turn_i32((int32_t)t, frac) != ref_rad_to_turn_i32((int32_t)t, frac);
        }
    }
    for (uint64_t u = 0; u < (1ull << 32);
         u += ((u < 8u) || (u > 0xFFFFFFF0u) || ((u >> 4) == 0x8000000u)) ? 1u : 61u) {
        bad += ot_turn_to_rad_q28((uq0_32_t)u) != ref_turn_to_rad_q28((uq0_32_t)u);
    }
    for (uint32_t u = 0x7FFFFFF0u; u != 0x80000010u; u++) {
        bad += ot_turn_to_rad_q28(u) != ref_turn_to_rad_q28(u);
    }
    assert_int_equal(bad, 0);
}

static void test_sincos_against_libm(void **state)
{
    (void)state;
    double worst = 0.0;
    /* Every turn value on a fine odd-step grid, plus the segment edges of the table. */
    for (uint64_t t = 0; t < (1ull << 32); t += 104729u) {
        q1_30_t s;
        q1_30_t c;
        ot_sincos_turn_q30((uq0_32_t)t, &s, &c);
        const double a = 2.0 * T_PI * (double)t / 4294967296.0;
        worst = fmax(worst, fmax(fabs(t_q30(s) - sin(a)), fabs(t_q30(c) - cos(a))));
    }
    for (uint32_t k = 0; k < 512u; k++) {
        q1_30_t s;
        q1_30_t c;
        const uint32_t t = k << 23;
        ot_sincos_turn_q30(t, &s, &c);
        const double a = 2.0 * T_PI * (double)t / 4294967296.0;
        worst = fmax(worst, fmax(fabs(t_q30(s) - sin(a)), fabs(t_q30(c) - cos(a))));
        assert_true((s <= (1 << 30)) && (s >= -(1 << 30)) && (c <= (1 << 30)) && (c >= -(1 << 30)));
    }
    print_message("sin/cos: worst error %.2f LSB of Q1.30\n", worst / LSB30);
    assert_true(worst <= 3.0 * LSB30);
}

static void test_sincos_of_radians_any_range(void **state)
{
    (void)state;
    /* Q3.28 covers +-8 rad: unwrapped angles must give the same sine as their wrapped value. */
    for (double a = -7.99; a < 7.99; a += 0.0137) {
        q1_30_t s;
        q1_30_t c;
        ot_sincos_q30(t_to_q28(a), &s, &c);
        const double aq = t_q28(t_to_q28(a));
        assert_true(fabs(t_q30(s) - sin(aq)) <= 4.0 * LSB30);
        assert_true(fabs(t_q30(c) - cos(aq)) <= 4.0 * LSB30);
    }
    q1_30_t s;
    q1_30_t c;
    ot_sincos_q30(INT32_MIN, &s, &c);
    assert_true(fabs(t_q30(s) - sin(-8.0)) <= 4.0 * LSB30);
    ot_sincos_q30(INT32_MAX, &s, &c);
    assert_true(fabs(t_q30(c) - cos(t_q28(INT32_MAX))) <= 4.0 * LSB30);
}

static void test_wrap_at_plus_minus_pi(void **state)
{
    (void)state;
    /* OT_PI_Q28 is pi rounded up (by 0.47 LSB), so it lies just past +pi and wraps to just past
     * -pi; -OT_PI_Q28 lies just past -pi and wraps to just below +pi. Around both ends the
     * result is the real wrap to within one LSB, and always inside [-OT_PI_Q28, OT_PI_Q28). */
    for (int32_t k = -4; k <= 4; k++) {
        const int32_t ends[2] = { OT_PI_Q28 + k, -OT_PI_Q28 + k };
        for (int e = 0; e < 2; e++) {
            const q3_28_t w = ot_wrap_q28(ends[e]);
            assert_true((w >= -OT_PI_Q28) && (w < OT_PI_Q28));
            const double real = t_wrap(t_q28(ends[e]));
            assert_true(fabs(t_wrap(t_q28(w) - real)) <= 1.0 / 268435456.0);
            assert_true(fabs(t_q28(w) - real) <= 1.0 / 268435456.0 || fabs(fabs(real) - T_PI) < 3e-9);
        }
    }
    assert_true(ot_wrap_q28(OT_PI_Q28) < 0);  /* past +pi: the negative end */
    assert_true(ot_wrap_q28(-OT_PI_Q28) > 0); /* past -pi: the positive end */
    assert_int_equal(ot_wrap_q28(OT_PI_Q28 - 2), OT_PI_Q28 - 2);
    assert_int_equal(ot_wrap_q28(-OT_PI_Q28 + 2), -OT_PI_Q28 + 2);
    assert_int_equal(ot_wrap_q28(0), 0);
    assert_true(ot_turn_to_rad_q28(0x80000000u) <= -OT_PI_Q28 + 1); /* half a turn: the bottom */
    assert_true(ot_turn_to_rad_q28(0x7FFFFFFFu) >= OT_PI_Q28 - 2);
    for (double a = -7.99; a < 7.99; a += 0.00731) {
        const q3_28_t w = ot_wrap_q28(t_to_q28(a));
        assert_true((w >= -OT_PI_Q28) && (w < OT_PI_Q28));
        const double d = t_q28(w) - t_wrap(t_q28(t_to_q28(a)));
        assert_true(fabs(t_wrap(d)) <= 2.0 / 268435456.0);
    }
    assert_true(fabs(t_q28(ot_wrap_q28(INT32_MAX)) - t_wrap(8.0)) < 1e-8);
    assert_true(fabs(t_q28(ot_wrap_q28(INT32_MIN)) - t_wrap(-8.0)) < 1e-8);
}

static void test_turn_conversion_other_formats(void **state)
{
    (void)state;
    /* 2048 rad in Q11.20 is 325.95 turns; only the fraction survives. */
    const double a = 2047.5;
    const uq0_32_t t = ot_rad_to_turn_i32(t_to_q20(a), 20);
    const double expect = fmod(a / (2.0 * T_PI), 1.0) * 4294967296.0;
    assert_true(fabs((double)t - expect) < 4096.0); /* Q11.20 input resolution: 1e-6 rad */
    assert_true(ot_rad_to_turn_i32(t_to_q28(T_PI / 2.0), 28) - 0x40000000u + 2u <= 4u);
}

static void test_atan2_all_quadrants(void **state)
{
    (void)state;
    double worst = 0.0;
    for (double a = -T_PI; a < T_PI; a += 0.00173) {
        for (int mag = 0; mag < 4; mag++) {
            const double r = (mag == 0) ? 3.0 : (mag == 1) ? 1e3 : (mag == 2) ? 2e5 : 2.1e9;
            const int32_t y = (int32_t)llround(r * sin(a));
            const int32_t x = (int32_t)llround(r * cos(a));
            if ((x == 0) && (y == 0)) {
                continue;
            }
            const double err = fabs(t_wrap(t_q28(ot_atan2_q28(y, x)) - atan2((double)y, (double)x)));
            if (mag >= 2) {
                worst = fmax(worst, err);
            }
            assert_true(err <= 2e-8 + 1.0 / r);
        }
    }
    print_message("atan2: worst error %.2e rad\n", worst);
    assert_true(worst <= 2e-8);
}

static void test_atan2_axes_and_corners(void **state)
{
    (void)state;
    assert_int_equal(ot_atan2_q28(0, 0), 0);
    assert_true(abs(ot_atan2_q28(0, 5)) <= 4);
    assert_true(abs(ot_atan2_q28(5, 0) - (OT_PI_Q28 / 2)) <= 8);
    assert_true(abs(ot_atan2_q28(-5, 0) + (OT_PI_Q28 / 2)) <= 8);
    assert_true(ot_atan2_q28(0, -5) <= -OT_PI_Q28 + 2); /* [-pi, pi): +pi is -pi */
    /* Just either side of the cut at pi: the right angle modulo 2 pi, inside the range. */
    assert_true(fabs(t_wrap(t_q28(ot_atan2_q28(-1, -INT32_MAX)) - atan2(-1.0, -(double)INT32_MAX))) < 1e-8);
    assert_true(fabs(t_wrap(t_q28(ot_atan2_q28(1, -INT32_MAX)) - atan2(1.0, -(double)INT32_MAX))) < 1e-8);
    assert_true(ot_atan2_q28(1, -INT32_MAX) < OT_PI_Q28);
    const q3_28_t q = ot_atan2_q28(INT32_MIN, INT32_MIN); /* -3 pi / 4 */
    assert_true(fabs(t_q28(q) + 0.75 * T_PI) < 2e-8);
    assert_true(fabs(t_q28(ot_atan2_q28(INT32_MAX, INT32_MIN)) - 0.75 * T_PI) < 2e-8);
    assert_true(fabs(t_q28(ot_atan2_q28(1, 1)) - 0.25 * T_PI) < 2e-8);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sincos_against_libm),
        cmocka_unit_test(test_sincos_of_radians_any_range),
        cmocka_unit_test(test_wrap_at_plus_minus_pi),
        cmocka_unit_test(test_turn_conversion_other_formats),
        cmocka_unit_test(test_atan2_all_quadrants),
        cmocka_unit_test(test_atan2_axes_and_corners),
        cmocka_unit_test(test_sincos_matches_reference),
        cmocka_unit_test(test_atan2_matches_reference),
        cmocka_unit_test(test_turn_conversions_match_reference),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
