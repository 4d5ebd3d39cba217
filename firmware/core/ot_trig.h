/* ot_trig.h: sine and cosine from a quarter-wave table with a cubic correction, CORDIC atan2,
 * and angle wrapping. Formats: angles in Q3.28 rad or uq0_32_t turns, sin/cos in Q1.30. */
#ifndef OT_TRIG_H
#define OT_TRIG_H

#include "ot_fixed.h"
#include "ot_types.h"

#define OT_SIN_SEGMENTS 128 /* table points per quarter turn (generated; gen_trig_tables.py) */
#define OT_ATAN_STEPS   30  /* CORDIC iterations; atan(2^-29) is 2 LSB of Q1.30 */

extern const q1_30_t ot_sin_table_q30[OT_SIN_SEGMENTS + 1];
extern const q1_30_t ot_atan_table_q30[OT_ATAN_STEPS];

/* Angle in radians, `frac` fractional bits (0 <= frac <= 30), to turns modulo one turn.
 * Scaling and overflow: turns * 2^32 = theta * 2^(32 - frac) / 2 pi = theta * (8/pi in Q2.29)
 * / 2^(frac + 1); the product is < 2^62 in int64, and the narrowing to uint32 is the
 * (well-defined) modulo-2^32 wrap. Error < 0.1 LSB of turns. */
OT_HOT uq0_32_t ot_rad_to_turn_i32(int32_t theta, unsigned frac)
{
    /* 8/pi in Q2.29, rounded to nearest. Inline: the callers' frac is a constant. |product| < 2^62,
     * so the rounding needs no clamp, and the low 32 bits of the shifted sum are the same from a
     * logical shift as from an arithmetic one. */
    const int64_t p = (int64_t)theta * 1367130551 + ((int64_t)1 << frac);
    return (uq0_32_t)((uint64_t)p >> (frac + 1u));
}

/* Turns to radians in Q3.28, in [-pi, pi) (magnitude at most OT_PI_Q28 - 1).
 * Scaling: signed turn * round(pi/8 * 2^32) < 2^62, shifted by 32. */
OT_HOT q3_28_t ot_turn_to_rad_q28(uq0_32_t turn)
{
    /* Read the turn as a signed fraction in [-1/2, 1/2) without an implementation-defined cast;
     * pi/8 in Q0.32, rounded to nearest. */
    const int32_t s = ot_i32_of_bits(turn);
    /* |s * pi/8| < 2^62: the rounding shift by 32 needs no clamp, and keeps the high word. */
    return (q3_28_t)ot_asr_i64((int64_t)s * 1686629713 + ((int64_t)1 << 31), 32u);
}

/* Wrap a Q3.28 angle to [-pi, pi) (through turns; error <= 1 LSB). */
q3_28_t ot_wrap_q28(q3_28_t theta);

/* sin and cos of an angle in turns, in Q1.30, error <= 3 LSB.
 * Scaling and overflow: table value (<= 2^30) * correction (<= 2^30) < 2^61 in int64, shifted
 * by 30; the residual angle within a segment is < 0.0123 rad, so the cubic Taylor step
 * leaves < 1 LSB. Results lie in [-2^30, 2^30]. */
void ot_sincos_turn_q30(uq0_32_t turn, q1_30_t *s, q1_30_t *c);

/* sin and cos of a Q3.28 angle (any value in range, not necessarily wrapped). */
void ot_sincos_q30(q3_28_t theta, q1_30_t *s, q1_30_t *c);

/* atan2(y, x) in Q3.28, in [-pi, pi); y and x share any one Q format; atan2(0, 0) = 0.
 * Scaling and overflow: the inputs are normalised in int64 so the larger lies in [2^30, 2^31];
 * CORDIC growth (1.65 * sqrt 2) keeps them below 2^33, and from the fourth step y fits int32.
 * The angle accumulates in Q1.30 (|z| < 1.75); error <= 16 LSB of Q1.30 (1.5e-8 rad). */
q3_28_t ot_atan2_q28(int32_t y, int32_t x);

#endif /* OT_TRIG_H */
