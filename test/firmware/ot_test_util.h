/* ot_test_util.h: helpers shared by the cmocka suites: real <-> fixed conversion, a tiny
 * deterministic random generator, and double-precision copies of the compiled gains. */
#ifndef OT_TEST_UTIL_H
#define OT_TEST_UTIL_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdlib.h>
#include <stdint.h>
#include <cmocka.h>

#include "ot_gains.h"
#include "ot_types.h"

#define T_PI 3.14159265358979323846

static inline double t_q20(int32_t v)
{
    return (double)v / 1048576.0;
}
static inline double t_q28(int32_t v)
{
    return (double)v / 268435456.0;
}
static inline double t_q30(int32_t v)
{
    return (double)v / 1073741824.0;
}
static inline int32_t t_to_q20(double v)
{
    return (int32_t)llround(v * 1048576.0);
}
static inline int32_t t_to_q28(double v)
{
    return (int32_t)llround(v * 268435456.0);
}
static inline double t_frac(int32_t v, unsigned f)
{
    return ldexp((double)v, -(int)f);
}

/* xorshift64*: reproducible inputs without libc's rand. */
static inline uint64_t t_rand_u64(uint64_t *s)
{
    *s ^= *s >> 12;
    *s ^= *s << 25;
    *s ^= *s >> 27;
    return *s * 2685821657736338717ull;
}

static inline double t_uniform(uint64_t *s, double lo, double hi)
{
    return lo + (hi - lo) * ((double)(t_rand_u64(s) >> 11) / 9007199254740992.0);
}

static inline double t_wrap(double a)
{
    double w = fmod(a + T_PI, 2.0 * T_PI);
    if (w < 0.0) {
        w += 2.0 * T_PI;
    }
    return w - T_PI;
}

/* The value of a 3x3 gains matrix entry in double. */
static inline double t_m3(const int32_t (*m)[3], unsigned f, int i, int j)
{
    return t_frac(m[i][j], f);
}

#endif /* OT_TEST_UTIL_H */
