/* ot_fixed.c: the out-of-line fixed-point primitives (division and small matrix products). */
#include "ot_fixed.h"

int64_t ot_div_round_i64(int64_t num, int64_t den)
{
    /* Work on magnitudes so that rounding is symmetric; |num| < 2^62 keeps negation safe. */
    const int neg = (num < 0);
    const int64_t mag = neg ? -num : num;
    const int64_t q = (mag + den / 2) / den;
    return neg ? -q : q;
}

int32_t ot_div_sat_i32(int32_t num, int32_t den, unsigned s)
{
    if (den == 0) {
        return (num < 0) ? INT32_MIN : INT32_MAX;
    }
    int64_t n = (int64_t)num * ((int64_t)1 << s);
    int64_t d = den;
    if (d < 0) {
        n = -n;
        d = -d;
    }
    return ot_sat_i64_i32(ot_div_round_i64(n, d));
}

void ot_mat3_vec_i32(const int32_t m[3][3], unsigned frac, const int32_t x[3], int32_t y[3])
{
    const int64_t x0 = x[0];
    const int64_t x1 = x[1];
    const int64_t x2 = x[2];
    for (unsigned i = 0; i < 3u; i++) {
        y[i] = ot_round_sat_i32(m[i][0] * x0 + m[i][1] * x1 + m[i][2] * x2, frac);
    }
}

void ot_mat36_vec_i32(const int32_t m[3][6], unsigned frac, const int32_t x[6], int32_t y[3])
{
    for (unsigned i = 0; i < 3u; i++) {
        const int64_t lo = (int64_t)m[i][0] * x[0] + (int64_t)m[i][1] * x[1] + (int64_t)m[i][2] * x[2];
        const int64_t hi = (int64_t)m[i][3] * x[3] + (int64_t)m[i][4] * x[4] + (int64_t)m[i][5] * x[5];
        /* Each half is < 2^62.6 before the shift and < 2^55 after (frac >= 8), so the sum is safe. */
        y[i] = ot_sat_i64_i32(ot_rshift_round_i64(lo, frac) + ot_rshift_round_i64(hi, frac));
    }
}

void ot_diag3_vec_i32(const int32_t d[3], unsigned frac, const int32_t x[3], int32_t y[3])
{
    for (unsigned i = 0; i < 3u; i++) {
        y[i] = ot_mul_sat_i32(d[i], x[i], frac);
    }
}

void ot_vec3_add_sat_i32(const int32_t a[3], const int32_t b[3], int32_t y[3])
{
    for (unsigned i = 0; i < 3u; i++) {
        y[i] = ot_add_sat_i32(a[i], b[i]);
    }
}
