/* exact_sum.c: the correctly rounded sum of an array of doubles, for omnitrack.logs (loaded with
 * ctypes). The exact sum is kept as non-overlapping partials (Shewchuk's algorithm, as Python's
 * math.fsum keeps it) and rounded once, half to even: the result is the one double nearest the
 * exact sum, so it has the bits math.fsum gives, whatever the order of the terms. A term that is
 * not finite, a partial that overflows or more partials than fit are left to math.fsum, which
 * has rules for them. */
#include <math.h>
#include <stdint.h>

/* Non-overlapping partials of doubles span at most 2098 bits, 53 a partial: about 40 of them. */
#define MAX_PARTIALS 64

/* *out = the correctly rounded sum of the n doubles at x; returns 0, or 1 when the caller must
 * sum them itself (a term that is not finite, an overflow, or too many partials). */
int ot_exact_sum(const double *x, int64_t n, double *out)
{
    double p[MAX_PARTIALS];
    int m = 0;
    for (int64_t i = 0; i < n; i++) {
        double v = x[i];
        if (!isfinite(v)) {
            return 1;
        }
        int j = 0;
        for (int k = 0; k < m; k++) {
            double y = p[k];
            if (fabs(v) < fabs(y)) {
                const double t = v;
                v = y;
                y = t;
            }
            const double hi = v + y;
            const double lo = y - (hi - v);
            if (lo != 0.0) {
                p[j++] = lo;
            }
            v = hi;
        }
        if (!isfinite(v) || (j == MAX_PARTIALS)) {
            return 1;
        }
        if (v != 0.0) { /* as math.fsum: no zero partial, so that a sum of zeros is +0.0 */
            p[j++] = v;
        }
        m = j;
    }
    double hi = 0.0;
    if (m > 0) {
        double lo = 0.0;
        hi = p[--m];
        /* from the largest partial down, until the rounding is no longer exact */
        while (m > 0) {
            const double a = hi;
            const double y = p[--m];
            hi = a + y;
            lo = y - (hi - a);
            if (lo != 0.0) {
                break;
            }
        }
        /* half to even across the partials: a half-way lo is broken by the sign of the rest */
        if ((m > 0) && (((lo < 0.0) && (p[m - 1] < 0.0)) || ((lo > 0.0) && (p[m - 1] > 0.0)))) {
            const double y = lo * 2.0;
            const double a = hi + y;
            if (y == a - hi) {
                hi = a;
            }
        }
    }
    *out = hi;
    return 0;
}
