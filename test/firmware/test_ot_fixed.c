/* test_ot_fixed.c: saturating arithmetic and matrix products at their corners and against
 * exact 128-bit integer references; the 32-bit forms of rounding and saturating addition against
 * the int64 formulas they replaced, bit for bit. */
#include "ot_test_util.h"
#include "ot_fixed.h"

static int32_t ref_sat(__int128 v)
{
    if (v > INT32_MAX) {
        return INT32_MAX;
    }
    if (v < INT32_MIN) {
        return INT32_MIN;
    }
    return (int32_t)v;
}

/* floor((v + 2^(s-1)) / 2^s) in exact arithmetic. */
static __int128 ref_round_shift(__int128 v, unsigned s)
{
    __int128 d = (__int128)1 << s;
    __int128 n = v + (d >> 1);
    __int128 q = n / d;
    if ((n % d != 0) && (n < 0)) {
        q -= 1;
    }
    return q;
}

/* The replaced formulas, kept verbatim: int64 sums clamped, and round-then-clamp. */
static int32_t ref_sat_i64_i32(int64_t x)
{
    if (x > INT32_MAX) {
        return INT32_MAX;
    }
    if (x < INT32_MIN) {
        return INT32_MIN;
    }
    return (int32_t)x;
}

static int64_t ref_rshift_round_i64(int64_t x, unsigned s)
{
    const int64_t half = (int64_t)1 << (s - 1u);
    if (x > INT64_MAX - half) {
        x = INT64_MAX - half;
    }
    x += half;
    return (x < 0) ? ~(~x >> s) : (x >> s);
}

/* Random int64 of a random width (1..64 bits) and sign: every magnitude class equally. */
static int64_t rand_i64_any_width(uint64_t *rng)
{
    const uint64_t r = t_rand_u64(rng);
    const unsigned w = 1u + (unsigned)(t_rand_u64(rng) % 64u);
    const uint64_t mag = (w >= 64u) ? r : (r & ((1ull << w) - 1u));
    return ((t_rand_u64(rng) & 1u) != 0u) ? (int64_t)(0u - mag) : (int64_t)mag;
}

static void test_round_sat_matches_reference(void **state)
{
    (void)state;
    unsigned bad = 0;
    uint64_t rng = 11;
    for (unsigned s = 1; s <= 62u; s++) {
        /* The edges every branch separates for this shift: the clamp near INT64_MAX, the half,
         * the two rails of the result, and the 2^32 steps of the word split. */
        const __int128 p = (__int128)1 << (s - 1u);
        const __int128 top = ((__int128)1 << (31u + s)) - p;  /* the least x that rounds to 2^31 */
        const __int128 bot = -((__int128)1 << (31u + s)) - p; /* the least x that rounds above -2^31-1 */
        const __int128 edges[] = { INT64_MIN,
                                   INT64_MAX,
                                   INT64_MAX - p,
                                   -p,
                                   p,
                                   0,
                                   top,
                                   bot,
                                   (__int128)1 << 32,
                                   -((__int128)1 << 32),
                                   (__int128)3 << 40,
                                   -((__int128)3 << 40) };
        for (unsigned e = 0; e < sizeof edges / sizeof edges[0]; e++) {
            for (int d = -3; d <= 3; d++) {
                const __int128 v = edges[e] + d;
                if ((v < INT64_MIN) || (v > INT64_MAX)) {
                    continue;
                }
                const int64_t x = (int64_t)v;
                bad += ot_round_sat_i32(x, s) != ref_sat_i64_i32(ref_rshift_round_i64(x, s));
                if (v <= INT64_MAX - p) { /* the domain of the form without the clamp */
                    bad += ot_round_sat_nc_i32(x, s) != ref_sat_i64_i32(ref_rshift_round_i64(x, s));
                }
            }
        }
        for (unsigned k = 0; k < 200000u; k++) {
            const int64_t x = rand_i64_any_width(&rng);
            const int32_t want = ref_sat_i64_i32(ref_rshift_round_i64(x, s));
            bad += ot_round_sat_i32(x, s) != want;
            if (x <= INT64_MAX - (int64_t)p) {
                bad += ot_round_sat_nc_i32(x, s) != want;
            }
        }
    }
    assert_int_equal(bad, 0);
}

static void test_add_sub_sat_match_reference(void **state)
{
    (void)state;
    unsigned bad = 0;
    const int32_t edge[] = { INT32_MIN, INT32_MIN + 1, INT32_MIN + 2, -(1 << 30),    -2,       -1, 0, 1,
                             2,         1 << 30,       INT32_MAX - 2, INT32_MAX - 1, INT32_MAX };
    const unsigned n = sizeof edge / sizeof edge[0];
    for (unsigned i = 0; i < n; i++) {
        for (unsigned j = 0; j < n; j++) {
            const int64_t a = edge[i];
            const int64_t b = edge[j];
            bad += ot_add_sat_i32(edge[i], edge[j]) != ref_sat_i64_i32(a + b);
            bad += ot_sub_sat_i32(edge[i], edge[j]) != ref_sat_i64_i32(a - b);
        }
    }
    uint64_t rng = 12;
    for (unsigned k = 0; k < (1u << 23); k++) {
        const uint64_t r = t_rand_u64(&rng);
        /* Operands of random widths, so that sums near the rails are common, and full-width ones. */
        const int32_t a = ot_asr_i32(ot_i32_of_bits((uint32_t)(r >> 10)), (unsigned)(r % 32u));
        const int32_t b = ot_asr_i32(ot_i32_of_bits((uint32_t)(r >> 32)), (unsigned)((r >> 5) % 32u));
        const int32_t fa = ot_i32_of_bits((uint32_t)(r >> 16));
        const int32_t fb = ot_i32_of_bits((uint32_t)(r >> 24) * 2654435761u);
        bad += ot_add_sat_i32(a, b) != ref_sat_i64_i32((int64_t)a + b);
        bad += ot_sub_sat_i32(a, b) != ref_sat_i64_i32((int64_t)a - b);
        bad += ot_add_sat_i32(fa, fb) != ref_sat_i64_i32((int64_t)fa + fb);
        bad += ot_sub_sat_i32(fa, fb) != ref_sat_i64_i32((int64_t)fa - fb);
    }
    assert_int_equal(bad, 0);
}

static void test_add_sub_neg_saturate(void **state)
{
    (void)state;
    assert_int_equal(ot_add_sat_i32(INT32_MAX, 1), INT32_MAX);
    assert_int_equal(ot_add_sat_i32(INT32_MIN, -1), INT32_MIN);
    assert_int_equal(ot_add_sat_i32(INT32_MAX, INT32_MIN), -1);
    assert_int_equal(ot_sub_sat_i32(INT32_MIN, 1), INT32_MIN);
    assert_int_equal(ot_sub_sat_i32(INT32_MAX, -1), INT32_MAX);
    assert_int_equal(ot_sub_sat_i32(0, INT32_MIN), INT32_MAX);
    assert_int_equal(ot_neg_sat_i32(INT32_MIN), INT32_MAX);
    assert_int_equal(ot_neg_sat_i32(INT32_MAX), -INT32_MAX);
    assert_int_equal(ot_add_sat_i32(-5, 3), -2);
}

static void test_rounding_shift_is_half_up(void **state)
{
    (void)state;
    assert_int_equal(ot_rshift_round_i64(3, 1), 2);   /* 1.5 -> 2 */
    assert_int_equal(ot_rshift_round_i64(-3, 1), -1); /* -1.5 -> -1 */
    assert_int_equal(ot_rshift_round_i64(-5, 2), -1); /* -1.25 -> -1 */
    /* Near INT64_MAX the addend is clamped: no overflow, and within one of the exact 2^62. */
    assert_true(((int64_t)1 << 62) - ot_rshift_round_i64(INT64_MAX, 1) <= 1);
    uint64_t s = 1;
    for (int k = 0; k < 20000; k++) {
        const int64_t v = (int64_t)(t_rand_u64(&s) >> 2) * (((k & 1) != 0) ? -1 : 1);
        const unsigned sh = 1u + (unsigned)(t_rand_u64(&s) % 62u);
        assert_true(ot_rshift_round_i64(v, sh) == (int64_t)ref_round_shift(v, sh));
    }
}

static void test_multiply_corners_and_random(void **state)
{
    (void)state;
    /* The corners: the largest products saturate instead of wrapping. */
    assert_int_equal(ot_mul_q20(INT32_MAX, INT32_MAX), INT32_MAX);
    assert_int_equal(ot_mul_q20(INT32_MIN, INT32_MIN), INT32_MAX);
    assert_int_equal(ot_mul_q20(INT32_MIN, INT32_MAX), INT32_MIN);
    assert_int_equal(ot_mul_q20(INT32_MIN, OT_Q20_ONE), INT32_MIN);
    assert_int_equal(ot_mul_q20(t_to_q20(-1.5), t_to_q20(2.0)), t_to_q20(-3.0));
    assert_int_equal(ot_mul_q20_q30(t_to_q20(7.0), INT32_MIN), t_to_q20(-14.0));
    uint64_t s = 2;
    for (int k = 0; k < 20000; k++) {
        const int32_t a = (int32_t)(uint32_t)t_rand_u64(&s);
        const int32_t b = (int32_t)(uint32_t)t_rand_u64(&s);
        const unsigned sh = 1u + (unsigned)(t_rand_u64(&s) % 46u);
        assert_int_equal(ot_mul_sat_i32(a, b, sh), ref_sat(ref_round_shift((__int128)a * b, sh)));
    }
}

static void test_divide_corners_and_random(void **state)
{
    (void)state;
    assert_int_equal(ot_div_sat_i32(1, 0, 20), INT32_MAX);
    assert_int_equal(ot_div_sat_i32(-1, 0, 20), INT32_MIN);
    assert_int_equal(ot_div_sat_i32(0, 0, 20), INT32_MAX);
    assert_int_equal(ot_div_sat_i32(INT32_MIN, -1, 0), INT32_MAX);
    assert_int_equal(ot_div_sat_i32(INT32_MIN, 1, 31), INT32_MIN);
    assert_int_equal(ot_div_sat_i32(t_to_q20(1.0), t_to_q20(3.0), 20), 349525); /* 1/3, rounded */
    assert_int_equal(ot_div_sat_i32(-t_to_q20(1.0), t_to_q20(3.0), 20), -349525);
    assert_int_equal(ot_div_sat_i32(5, 2, 0), 3); /* half away from zero */
    assert_int_equal(ot_div_sat_i32(-5, 2, 0), -3);
    uint64_t s = 3;
    for (int k = 0; k < 20000; k++) {
        const int32_t n = (int32_t)(uint32_t)t_rand_u64(&s);
        int32_t d = (int32_t)(uint32_t)t_rand_u64(&s) >> (t_rand_u64(&s) % 31u);
        if (d == 0) {
            d = 7;
        }
        const unsigned sh = (unsigned)(t_rand_u64(&s) % 32u);
        const double exact = ldexp((double)n, (int)sh) / (double)d;
        const double r = (double)ot_div_sat_i32(n, d, sh);
        if (fabs(exact) < 2147483647.0) {
            assert_true(fabs(r - exact) <= 0.5 + 1e-12 * fabs(exact));
        } else {
            assert_true(r == ((exact > 0) ? (double)INT32_MAX : (double)INT32_MIN));
        }
    }
}

static void test_matrix_products_at_full_scale(void **state)
{
    (void)state;
    /* |M_ij| = 2^30 and |x_i| = 2^31: the largest the contract allows, no int64 overflow. */
    const int32_t m[3][3] = { { 1 << 30, 1 << 30, 1 << 30 },
                              { -(1 << 30), -(1 << 30), -(1 << 30) },
                              { 1 << 30, -(1 << 30), 0 } };
    const int32_t x[3] = { INT32_MIN, INT32_MIN, INT32_MIN };
    int32_t y[3];
    ot_mat3_vec_i32(m, 8, x, y);
    assert_int_equal(y[0], INT32_MIN);
    assert_int_equal(y[1], INT32_MAX);
    assert_int_equal(y[2], 0);
    const int32_t m6[3][6] = { { 1 << 30, 1 << 30, 1 << 30, 1 << 30, 1 << 30, 1 << 30 },
                               { -(1 << 30), -(1 << 30), -(1 << 30), -(1 << 30), -(1 << 30), -(1 << 30) },
                               { 1, 0, 0, 0, 0, 0 } };
    const int32_t x6[6] = { INT32_MIN, INT32_MIN, INT32_MIN, INT32_MIN, INT32_MIN, INT32_MIN };
    ot_mat36_vec_i32(m6, 46, x6, y);
    assert_int_equal(y[0], (int32_t)(-6 * ((int64_t)1 << 15))); /* 6 * 2^30 * 2^31 / 2^46 */
    assert_int_equal(y[1], (int32_t)(6 * ((int64_t)1 << 15)));
    assert_int_equal(y[2], 0);
    uint64_t s = 4;
    for (int k = 0; k < 5000; k++) {
        int32_t a[3][3];
        int32_t v[3];
        for (int i = 0; i < 9; i++) {
            a[i / 3][i % 3] = (int32_t)((int64_t)(t_rand_u64(&s) % (1u << 31)) - (1 << 30));
        }
        for (int i = 0; i < 3; i++) {
            v[i] = (int32_t)(uint32_t)t_rand_u64(&s);
        }
        const unsigned f = 8u + (unsigned)(t_rand_u64(&s) % 39u);
        ot_mat3_vec_i32((const int32_t(*)[3])a, f, v, y);
        for (int i = 0; i < 3; i++) {
            const __int128 acc =
                (__int128)a[i][0] * v[0] + (__int128)a[i][1] * v[1] + (__int128)a[i][2] * v[2];
            assert_int_equal(y[i], ref_sat(ref_round_shift(acc, f)));
        }
    }
}

static void test_rails(void **state)
{
    (void)state;
    assert_true(ot_at_rail_i32(INT32_MAX));
    assert_true(ot_at_rail_i32(INT32_MIN));
    assert_true(ot_at_rail_i32(-INT32_MAX));
    assert_false(ot_at_rail_i32(INT32_MAX - 1));
    assert_false(ot_at_rail_i32(0));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_add_sub_neg_saturate),
        cmocka_unit_test(test_rounding_shift_is_half_up),
        cmocka_unit_test(test_multiply_corners_and_random),
        cmocka_unit_test(test_divide_corners_and_random),
        cmocka_unit_test(test_matrix_products_at_full_scale),
        cmocka_unit_test(test_rails),
        cmocka_unit_test(test_round_sat_matches_reference),
        cmocka_unit_test(test_add_sub_sat_match_reference),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
