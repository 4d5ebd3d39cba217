/* path_search.c: the local search of omnitrack.logs.path_error (the robot's distance to its
 * path, position by position), compiled: the same steps and the same arithmetic as
 * LocalSearch, whose fixed point over a block is this chain taken in order. Distances to a
 * window of segments use that module's table formula (the square root of the sum of squares);
 * distances to one segment use hypot, as numpy's do; ties go to the first segment, as argmin's.
 * Segment numbers are unwrapped on a periodic curve and taken modulo its length. */
#include <math.h>
#include <stdint.h>

struct ot_curve {
    const double *ax, *ay, *dx, *dy, *inv; /* segment k runs from a[k] to a[k] + d[k] */
    int64_t n;
    int32_t periodic;
};

struct ot_search {
    int64_t window, reach;
    double on_curve_m, restart_m;
    /* the state carried from one block to the next */
    int64_t k, k_max, k_set;
    int32_t has_k_set, set_on_curve;
    int64_t restarts;
    double excess;
};

static int64_t wrap(const struct ot_curve *c, int64_t k)
{
    const int64_t m = k % c->n;
    return (m < 0) ? m + c->n : m;
}

static int has(const struct ot_curve *c, int64_t k)
{
    return c->periodic || ((k >= 0) && (k < c->n));
}

/* PathCurve.distances' formula, to segment k (which must exist) */
static double table_distance(const struct ot_curve *c, int64_t k, double x, double y)
{
    const int64_t i = wrap(c, k);
    double px = x - c->ax[i], py = y - c->ay[i];
    double t = px * c->dx[i];
    t += py * c->dy[i];
    t *= c->inv[i];
    t = (t < 0.0) ? 0.0 : ((t > 1.0) ? 1.0 : t);
    px -= t * c->dx[i];
    py -= t * c->dy[i];
    px *= px;
    py *= py;
    px += py;
    return sqrt(px);
}

/* LocalSearch._point_distance's formula, to segment k (which must exist) */
static double point_distance(const struct ot_curve *c, int64_t k, double x, double y)
{
    const int64_t i = wrap(c, k);
    const double px = x - c->ax[i], py = y - c->ay[i];
    const double t = fmin(fmax((px * c->dx[i] + py * c->dy[i]) * c->inv[i], 0.0), 1.0);
    return hypot(px - t * c->dx[i], py - t * c->dy[i]);
}

/* PathCurve.nearest: the first nearest of segments lo..hi-1 (those that exist on a curve that is
 * not periodic), numbered as there */
static int64_t nearest(const struct ot_curve *c, double x, double y, int64_t lo, int64_t hi, double *dist)
{
    if (!c->periodic) {
        lo = (lo < 0) ? 0 : lo;
        hi = (hi > c->n) ? c->n : hi;
    }
    int64_t best = lo;
    double d = INFINITY;
    for (int64_t k = lo; k < hi; k++) {
        const double dk = table_distance(c, k, x, y);
        if (dk < d) {
            d = dk;
            best = k;
        }
    }
    *dist = d;
    return best;
}

/* follow_set_point: the set point's segment and its distance */
static double follow_set_point(const struct ot_curve *c, struct ot_search *s, double x, double y)
{
    int64_t k = s->has_k_set ? s->k_set : 0;
    double d = point_distance(c, k, x, y);
    for (int64_t step = 0; step < s->window; step++) {
        int moved = 0;
        const int64_t next[2] = { k + 1, k - 1 };
        for (int j = 0; (j < 2) && !moved; j++) {
            if (has(c, next[j])) {
                const double dn = point_distance(c, next[j], x, y);
                if (dn < d) {
                    k = next[j];
                    d = dn;
                    moved = 1;
                }
            }
        }
        if (!moved) {
            break;
        }
    }
    if ((d > s->on_curve_m) && s->set_on_curve) {
        /* jumped: the whole curve, numbered nearest where the climb ended */
        const int64_t near = k;
        k = nearest(c, x, y, 0, c->n, &d);
        if (c->periodic) {
            const int64_t half = c->n / 2;
            k = near + wrap(c, k - near + half) - half;
        }
    }
    s->set_on_curve = d <= s->on_curve_m;
    s->k_set = k;
    s->has_k_set = 1;
    return d;
}

/* The distance recorded for each of m positions (rows of x, y, xd, yd; NaN where the set point
 * is not known), in order, into dist; the state goes on in s. */
void ot_path_search(const struct ot_curve *c, struct ot_search *s, const double *rows, int64_t m,
                    double *dist)
{
    const int64_t w = s->window;
    for (int64_t r = 0; r < m; r++) {
        const double x = rows[4 * r], y = rows[4 * r + 1], xd = rows[4 * r + 2], yd = rows[4 * r + 3];
        double cap = INFINITY;
        if (isfinite(xd) && isfinite(yd)) {
            cap = hypot(x - xd, y - yd) + follow_set_point(c, s, xd, yd);
        }
        if (!(isfinite(x) && isfinite(y))) {
            dist[r] = INFINITY; /* no position: the search stays where it was */
            continue;
        }
        int64_t a = (s->k - w > s->k_max - w) ? s->k - w : s->k_max - w;
        int64_t b = s->k + w + 1;
        if (!c->periodic) {
            a = (a < 0) ? 0 : a;
            b = (b > c->n) ? c->n : b;
        }
        double d;
        int64_t best = nearest(c, x, y, a, b, &d);
        int lost = d > cap + s->restart_m;
        if (!lost && (best == a) && has(c, a - 1)) {
            /* held at the back of its window while the robot goes back over the part it came by */
            lost = point_distance(c, a - 1, x, y) < d;
        }
        if (lost) {
            s->restarts++;
            int64_t lo = a, hi = b + s->reach;
            if (s->has_k_set) {
                lo = (s->k_set < lo) ? s->k_set : lo;
                hi = (s->k_set + w + 1 > hi) ? s->k_set + w + 1 : hi;
            }
            hi = (lo + c->n < hi) ? lo + c->n : hi;
            best = nearest(c, x, y, lo, hi, &d);
            s->k = s->k_max = best;
        } else {
            s->k = best;
            s->k_max = (best > s->k_max) ? best : s->k_max;
        }
        if (d < INFINITY) {
            s->excess = fmax(s->excess, d - cap);
            d = fmin(d, cap); /* it holds by the triangle inequality, whatever the search */
        }
        dist[r] = d;
    }
}
