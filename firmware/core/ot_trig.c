/* ot_trig.c: table-driven sine/cosine, CORDIC atan2 and angle conversion. */
#include "ot_trig.h"
#include "ot_fixed.h"

q3_28_t ot_wrap_q28(q3_28_t theta)
{
    return ot_turn_to_rad_q28(ot_rad_to_turn_i32(theta, OT_Q28_FRAC));
}

void ot_sincos_turn_q30(uq0_32_t turn, q1_30_t *s, q1_30_t *c)
{
    const uint32_t quadrant = turn >> 30;
    const uint32_t idx = (turn >> 23) & 0x7Fu; /* 7 bits: OT_SIN_SEGMENTS = 128 */
    const uint32_t rest = turn & 0x7FFFFFu;    /* 23 bits of a segment */
    /* Every term of the residual is non-negative and narrow, so it is formed in unsigned 32-bit
     * words with 32 x 32 -> 64 products: round(x / 2^30) half up is (x + 2^29) >> 30, and the
     * constant divisions are 32-bit. This is the rounding of ot_rshift_round_i64, whose clamp
     * cannot act on these magnitudes, and the division of int64, on values >= 0. Residual angle
     * in Q1.30 rad: rest turns/2^32 * 2 pi = rest * pi/2 / 2^30, below 13176795 (< 2^24). */
    const uint32_t half = 1u << 29;
    const uint32_t d = (uint32_t)(((uint64_t)rest * (uint32_t)OT_HALF_PI_Q30 + half) >> 30);
    const uint32_t d2 = (uint32_t)(((uint64_t)d * d + half) >> 30);  /* < 161712 */
    const uint32_t d3 = (uint32_t)(((uint64_t)d2 * d + half) >> 30); /* < 1985 */
    /* cos d = 1 - d^2/2 + d^4/24 and sin d = d - d^3/6 to well below 1 LSB for d < 0.0123.
     * d^4/24 rounded is (round(d2^2 / 2^30) + 12) / 24, at most 1 here (d2^2 < 25 2^30): it is 1
     * exactly when d2^2 + 2^29 >= 12 2^30, that is d2 >= 111122. */
    const uint32_t cd = (1u << 30) - ((d2 + 1u) >> 1) + ((d2 >= 111122u) ? 1u : 0u);
    const uint32_t sd = d - (d3 + 3u) / 6u;
    const uint32_t ts = (uint32_t)ot_sin_table_q30[idx];
    const uint32_t tc = (uint32_t)ot_sin_table_q30[OT_SIN_SEGMENTS - idx];
    /* sin(a + d), cos(a + d) of the segment's start a in [0, pi/2): every factor is >= 0, and so is
     * tc cd - ts sd (its least, at the last residual of the last segment, is 2147321946), so
     * both sums round half up in uint64; they are below 2^61. */
    const q1_30_t sa = (q1_30_t)(((uint64_t)ts * cd + (uint64_t)tc * sd + half) >> 30);
    const q1_30_t ca = (q1_30_t)(((uint64_t)tc * cd - (uint64_t)ts * sd + half) >> 30);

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

void ot_sincos_q30(q3_28_t theta, q1_30_t *s, q1_30_t *c)
{
    ot_sincos_turn_q30(ot_rad_to_turn_i32(theta, OT_Q28_FRAC), s, c);
}

q3_28_t ot_atan2_q28(int32_t y, int32_t x)
{
    if ((x == 0) && (y == 0)) {
        return 0;
    }
    int64_t xx = x;
    int64_t yy = y;
    int64_t offset = 0;
    if (xx < 0) {
        /* Rotate by pi into the right half-plane, where CORDIC vectoring converges. */
        xx = -xx;
        yy = -yy;
        offset = (y >= 0) ? OT_PI_Q28 : -(int64_t)OT_PI_Q28;
    }
    /* Normalise so that max(|x|, |y|) lies in [2^30, 2^31] (2^31 only for INT32_MIN): full
     * precision for small inputs. That maximum fits a uint32. */
    const int64_t ay = (yy < 0) ? -yy : yy;
    const uint32_t m = (uint32_t)((xx > ay) ? xx : ay);
    /* The shift that brings m into [2^30, 2^31): its leading zeros less one, none for 2^31. */
    const unsigned lz = ot_nlz32(m);
    const unsigned shift = (lz > 0u) ? lz - 1u : 0u;
    xx *= (int64_t)1 << shift;
    yy *= (int64_t)1 << shift;

    int32_t z = 0;
#pragma GCC unroll 3
    for (unsigned i = 0; i < 3u; i++) {
        const int64_t dx = ot_asr_i64(yy, i);
        const int64_t dy = ot_asr_i64(xx, i);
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
    /* From step 3 on, the same floors run on 32-bit words. x starts in [0, 2^31] and never
     * decreases; a step moves y to y - (x >> i) when y > 0, else to y + (x >> i), so y stays
     * between its old value and -+(x >> i), and x grows by at most |y| / 2^i + 1. Hence
     * |y| <= 2^31 from step 1, x < 2^33 throughout and x >> i < 2^30 for i >= 3. After step 0
     * x >= 2^30, so step 2 takes at least 2^28 off a positive y: y lies in [-2^31, 2^31) from
     * then on, and y32 never overflows. */
    int32_t y32 = (int32_t)yy;
    uint64_t x64 = (uint64_t)xx;
#pragma GCC unroll 32
    for (unsigned i = 3; i < OT_ATAN_STEPS; i++) {
        const int32_t dx = ot_asr_i32(y32, i);
        const int32_t dy = (int32_t)(((uint32_t)x64 >> i) | ((uint32_t)(x64 >> 32) << (32u - i)));
        if (y32 > 0) {
            x64 += (uint64_t)(int64_t)dx;
            y32 -= dy;
            z += ot_atan_table_q30[i];
        } else {
            x64 -= (uint64_t)(int64_t)dx;
            y32 += dy;
            z -= ot_atan_table_q30[i];
        }
    }
    const int64_t r = ot_rshift_round_i64(z, 2u) + offset;
    /* +pi (y = 0, x < 0) is reported as -pi, the range being [-pi, pi). */
    return (q3_28_t)((r >= OT_PI_Q28) ? r - 2 * (int64_t)OT_PI_Q28 : r);
}
