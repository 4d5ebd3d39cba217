/* ot_fixed.h: saturating fixed-point arithmetic on int32 values of any Q format, and 3x3 products.
 * Formats: a suffix _i32 means "any int32 Q format, the caller passes the fractional bits";
 * _q20 fixes Q11.20. Every product is widened to int64, rounded half up, then saturated. */
#ifndef OT_FIXED_H
#define OT_FIXED_H

#include "ot_types.h"

#if defined(__ARM_FEATURE_DSP)
#include <arm_acle.h> /* __qadd, __qsub: the saturating adds of the DSP extension */
#endif

/* The rounding, saturation and 3x3 primitives are forced inline: at -Os GCC keeps them out of
 * line, and on a Cortex-M4 the call with its rounding set-up costs more than the work. */
#if defined(__GNUC__)
#define OT_HOT static inline __attribute__((always_inline))
#else
#define OT_HOT static inline
#endif

/* Clamp an int64 to the int32 range. */
OT_HOT int32_t ot_sat_i64_i32(int64_t x)
{
    if (x > INT32_MAX) {
        return INT32_MAX;
    }
    if (x < INT32_MIN) {
        return INT32_MIN;
    }
    return (int32_t)x;
}

/* True when a value sits on a rail of int32, i.e. a saturation has probably happened upstream. */
static inline int ot_at_rail_i32(int32_t x)
{
    return (x == INT32_MAX) || (x <= INT32_MIN + 1);
}

/* floor(x / 2^s) for 0 <= s <= 63 and x > INT64_MIN. C leaves >> of a negative value to the
 * implementation, so negative values are shifted as their complement (~x >= 0); compilers
 * turn this back into one arithmetic shift. */
static inline int64_t ot_asr_i64(int64_t x, unsigned s)
{
    return (x < 0) ? ~(~x >> s) : (x >> s);
}

/* floor(x / 2^s) for int32 and 0 <= s <= 31, the same way: one arithmetic shift in practice. */
static inline int32_t ot_asr_i32(int32_t x, unsigned s)
{
    return (x < 0) ? ~(~x >> s) : (x >> s);
}

/* round(x / 2^s), half up, for 1 <= s <= 62.
 * Scaling and overflow: adding 2^(s-1) cannot overflow unless x is within 2^(s-1) of INT64_MAX;
 * that case is clamped first. */
static inline int64_t ot_rshift_round_i64(int64_t x, unsigned s)
{
    const int64_t half = (int64_t)1 << (s - 1u);
    if (x > INT64_MAX - half) {
        x = INT64_MAX - half;
    }
    return ot_asr_i64(x + half, s);
}

/* Leading zero bits of x != 0: one CLZ instruction where the compiler has the builtin, else the
 * binary search that finds the same count. */
OT_HOT unsigned ot_nlz32(uint32_t x)
{
#if defined(__GNUC__)
    return (unsigned)__builtin_clz(x);
#else
    unsigned n = 0;
    for (unsigned step = 16u; step > 0u; step >>= 1) {
        if (x < (1u << (32u - step))) {
            x <<= step;
            n += step;
        }
    }
    return n;
#endif
}

/* The int32 whose two's complement bits are u (C leaves converting u >= 2^31 to the
 * implementation; compilers emit nothing for this). */
OT_HOT int32_t ot_i32_of_bits(uint32_t u)
{
    return (u < 0x80000000u) ? (int32_t)u : (int32_t)(u - 0x80000000u) + INT32_MIN;
}

/* a + b, saturated. Scaling: a, b and the result share one Q format. Where the core has the DSP
 * extension (Cortex-M4) this is its QADD, which is defined as exactly that clamp of the exact sum.
 * Elsewhere the sum is taken modulo 2^32; it overflowed exactly when its sign differs from both
 * a's and b's, and then the rail is a's sign. */
OT_HOT int32_t ot_add_sat_i32(int32_t a, int32_t b)
{
#if defined(__ARM_FEATURE_DSP)
    return __qadd(a, b);
#else
    const uint32_t u = (uint32_t)a + (uint32_t)b;
    if (((((uint32_t)a ^ u) & ((uint32_t)b ^ u)) >> 31) != 0u) {
        return (a < 0) ? INT32_MIN : INT32_MAX;
    }
    return ot_i32_of_bits(u);
#endif
}

/* a - b, saturated. Same scaling as ot_add_sat_i32: QSUB with the DSP extension; elsewhere it
 * overflowed exactly when a and b differ in sign and the result's sign is not a's. */
OT_HOT int32_t ot_sub_sat_i32(int32_t a, int32_t b)
{
#if defined(__ARM_FEATURE_DSP)
    return __qsub(a, b);
#else
    const uint32_t u = (uint32_t)a - (uint32_t)b;
    if (((((uint32_t)a ^ (uint32_t)b) & ((uint32_t)a ^ u)) >> 31) != 0u) {
        return (a < 0) ? INT32_MIN : INT32_MAX;
    }
    return ot_i32_of_bits(u);
#endif
}

/* -a, saturated (-INT32_MIN gives INT32_MAX). */
static inline int32_t ot_neg_sat_i32(int32_t a)
{
    return ot_sat_i64_i32(-(int64_t)a);
}

/* ot_round_sat_i32 for x <= INT64_MAX - 2^(s-1), where the half cannot overflow and the clamp
 * never acts: any product of two int32 (|x| <= 2^62), and any sum of two whose magnitude stays
 * below 2^63 - 2^(s-1). On 32-bit words: after the half, a shift of 32 or more leaves the high
 * word shifted, which always fits; a shorter one fits exactly when the shifted high word is the
 * sign of the low word. */
OT_HOT int32_t ot_round_sat_nc_i32(int64_t x, unsigned s)
{
    if (s < 32u) {
        /* The half lies in the low word: a 32-bit shift, and no 64-bit shift of a constant. */
        const uint64_t h = (uint64_t)x + (1u << (s - 1u)); /* as int64: no overflow */
        const int32_t hi = ot_i32_of_bits((uint32_t)(h >> 32));
        const int32_t rhi = ot_asr_i32(hi, s);
        const uint32_t rlo = ((uint32_t)h >> s) | ((uint32_t)hi << (32u - s));
        if ((uint32_t)rhi != 0u - (rlo >> 31)) {
            return (rhi < 0) ? INT32_MIN : INT32_MAX;
        }
        return ot_i32_of_bits(rlo);
    }
    /* The shifted high word always fits. */
    return ot_asr_i32((int32_t)ot_asr_i64(x + ((int64_t)1 << (s - 1u)), 32u), s - 32u);
}

/* ot_sat_i64_i32(ot_rshift_round_i64(x, s)) for any x and 1 <= s <= 62: the clamp, then the
 * above. */
OT_HOT int32_t ot_round_sat_i32(int64_t x, unsigned s)
{
    const int64_t half = (int64_t)1 << (s - 1u);
    if (x > INT64_MAX - half) {
        x = INT64_MAX - half;
    }
    return ot_round_sat_nc_i32(x, s);
}

/* round(a * b / 2^s), saturated, 1 <= s <= 62.
 * Scaling and overflow: Qa * Qb gives Q(fa + fb) in int64 (|a*b| <= 2^62, exact); shifting by s
 * gives Q(fa + fb - s). Saturation happens only in the final narrowing to int32. */
OT_HOT int32_t ot_mul_sat_i32(int32_t a, int32_t b, unsigned s)
{
    return ot_round_sat_nc_i32((int64_t)a * (int64_t)b, s);
}

/* Q11.20 * Q11.20 -> Q11.20, saturated. */
OT_HOT q11_20_t ot_mul_q20(q11_20_t a, q11_20_t b)
{
    return ot_mul_sat_i32(a, b, OT_Q20_FRAC);
}

/* Q11.20 * Q1.30 -> Q11.20 (scaling by a sine or cosine), saturated. */
OT_HOT q11_20_t ot_mul_q20_q30(q11_20_t a, q1_30_t b)
{
    return ot_mul_sat_i32(a, b, OT_Q30_FRAC);
}

/* round(num * 2^s / den), half away from zero, saturated; 0 <= s <= 31.
 * Scaling and overflow: num * 2^s < 2^62 fits int64, and the int64 quotient is narrowed with
 * saturation. den == 0 gives the rail of num's sign (and INT32_MAX for 0/0), never a trap. */
int32_t ot_div_sat_i32(int32_t num, int32_t den, unsigned s);

/* round(num / den) for int64, half away from zero, den > 0; no overflow for |num| < 2^62. */
int64_t ot_div_round_i64(int64_t num, int64_t den);

/* y = round(M x / 2^frac), saturated per component. M holds Q(frac) constants with
 * |M_ij| <= 2^30, x any int32 Q format; y has the format of x.
 * Scaling and overflow: each product is < 2^61, the sum of three < 2^63, so the int64
 * accumulator cannot overflow; saturation happens only in the final narrowing. 8 <= frac <= 46.
 * y must not alias x. */
void ot_mat3_vec_i32(const int32_t m[3][3], unsigned frac, const int32_t x[3], int32_t y[3]);

/* y = round(M x / 2^frac) for a 3x6 M (K_H chi). Same scaling as ot_mat3_vec_i32; the six terms are
 * summed as two rounded halves of three, so the accumulator stays below 2^63 (one extra LSB of rounding). */
void ot_mat36_vec_i32(const int32_t m[3][6], unsigned frac, const int32_t x[6], int32_t y[3]);

/* y_i = round(d_i x_i / 2^frac), saturated: a diagonal matrix times a vector. */
void ot_diag3_vec_i32(const int32_t d[3], unsigned frac, const int32_t x[3], int32_t y[3]);

/* y = a + b per component, saturated. y may alias a or b. */
void ot_vec3_add_sat_i32(const int32_t a[3], const int32_t b[3], int32_t y[3]);

#endif /* OT_FIXED_H */
