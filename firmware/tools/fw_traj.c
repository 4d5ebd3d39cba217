/* fw_traj.c: omnitrack-fw-traj samples one of the core's trajectories on a time grid and writes
 * X_d, Xdot_d, Xddot_d as CSV, so tests can compare them with analytic derivatives. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ot_csv.h"
#include "ot_traj.h"

static ot_path_t g_path;

static void usage(FILE *to)
{
    fprintf(to, "usage: omnitrack-fw-traj --traj rose|astroid|circle|path [--t0 S] [--start S]\n"
                "                         [--path SEGMENTS.csv] --from S --to S --step S\n"
                "Writes t,xd,yd,thd,vxd,vyd,wd,axd,ayd,alphad (SI units) for t = from, from+step, ..., to.\n"
                "SEGMENTS.csv: header duration_s,x0..x5,y0..y5,th0..th5; p(u) = sum c_j u^j, u = tau/T.\n");
}

static int number(const char *s, double *out)
{
    char *end = NULL;
    *out = strtod(s, &end);
    return (end != s) && (*end == '\0') && isfinite(*out);
}

static int load_path(const char *file)
{
    FILE *f = fopen(file, "r");
    if (f == NULL) {
        fprintf(stderr, "error: cannot open %s\n", file);
        return 0;
    }
    static const char *const cols[19] = {
        "duration_s", "x0", "x1", "x2",  "x3",  "x4",  "x5",  "y0",  "y1",  "y2",
        "y3",         "y4", "y5", "th0", "th1", "th2", "th3", "th4", "th5",
    };
    ot_csv_t csv = { 0 };
    int ok = ot_csv_next(&csv, f) && ot_csv_expect_header(&csv, cols, 19);
    ot_path_clear(&g_path);
    while (ok && ot_csv_next(&csv, f)) {
        if (csv.n != 19) {
            fprintf(stderr, "error: line %ld: expected 19 fields, got %d\n", csv.lineno, csv.n);
            ok = 0;
            break;
        }
        ot_path_segment_t seg;
        double v;
        ok = ot_csv_double(&csv, 0, cols[0], &v);
        seg.duration_us = (uint32_t)llround(v * 1e6);
        for (int k = 0; ok && (k < 18); k++) {
            ok = ot_csv_double(&csv, k + 1, cols[k + 1], &v)
                 && ot_csv_q20(&csv, v, cols[k + 1], &seg.coeff[k / 6][k % 6]);
        }
        if (ok && (ot_path_append(&g_path, &seg) != OT_OK)) {
            fprintf(stderr, "error: line %ld: segment refused (duration or count out of range)\n",
                    csv.lineno);
            ok = 0;
        }
    }
    ot_csv_free(&csv);
    fclose(f);
    return ok;
}

int main(int argc, char **argv)
{
    const char *kind_name = NULL;
    const char *path_file = NULL;
    double t0 = 150.0, start = 0.0, from = NAN, to = NAN, step = NAN;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *val = (i + 1 < argc) ? argv[i + 1] : NULL;
        int ok = (val != NULL);
        if (strcmp(a, "--traj") == 0) {
            kind_name = val;
        } else if (strcmp(a, "--path") == 0) {
            path_file = val;
        } else if (strcmp(a, "--t0") == 0) {
            ok = ok && number(val, &t0);
        } else if (strcmp(a, "--start") == 0) {
            ok = ok && number(val, &start);
        } else if (strcmp(a, "--from") == 0) {
            ok = ok && number(val, &from);
        } else if (strcmp(a, "--to") == 0) {
            ok = ok && number(val, &to);
        } else if (strcmp(a, "--step") == 0) {
            ok = ok && number(val, &step);
        } else if ((strcmp(a, "-h") == 0) || (strcmp(a, "--help") == 0)) {
            usage(stdout);
            return 0;
        } else {
            ok = 0;
        }
        if (!ok) {
            fprintf(stderr, "error: bad or incomplete argument '%s'\n", a);
            usage(stderr);
            return 2;
        }
        i++;
    }
    ot_traj_kind_t kind;
    if (kind_name == NULL) {
        fprintf(stderr, "error: --traj is required\n");
        return 2;
    } else if (strcmp(kind_name, "rose") == 0) {
        kind = OT_TRAJ_ROSE;
    } else if (strcmp(kind_name, "astroid") == 0) {
        kind = OT_TRAJ_ASTROID;
    } else if (strcmp(kind_name, "circle") == 0) {
        kind = OT_TRAJ_CIRCLE;
    } else if (strcmp(kind_name, "path") == 0) {
        kind = OT_TRAJ_PATH;
    } else {
        fprintf(stderr, "error: unknown trajectory '%s'\n", kind_name);
        return 2;
    }
    if (!(step > 0.0) || !(to >= from)) {
        fprintf(stderr, "error: need --from, --to >= from and --step > 0\n");
        return 2;
    }
    if ((kind == OT_TRAJ_PATH) && ((path_file == NULL) || !load_path(path_file))) {
        if (path_file == NULL) {
            fprintf(stderr, "error: --traj path needs --path FILE\n");
        }
        return 1;
    }
    ot_traj_t tr;
    if (ot_traj_init(&tr, kind, llround(t0 * 1e6), llround(start * 1e6), &g_path) != OT_OK) {
        fprintf(stderr, "error: trajectory parameters out of range (t0 must lie in [1 s, 2147 s))\n");
        return 1;
    }
    printf("t,xd,yd,thd,vxd,vyd,wd,axd,ayd,alphad\n");
    const long n = lround(floor((to - from) / step + 1e-9));
    for (long k = 0; k <= n; k++) {
        /* The core's clock is in whole microseconds; print the time it actually evaluated. */
        const long long t_us = llround((from + (double)k * step) * 1e6);
        const double t = (double)t_us * 1e-6;
        ot_traj_point_t p;
        if (ot_traj_eval_q20(&tr, t_us, &p) != OT_OK) {
            fprintf(stderr, "error: evaluation failed at t = %.6f s\n", t);
            return 1;
        }
        printf("%.6f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f\n", t, ot_host_from_q20(p.pose.x),
               ot_host_from_q20(p.pose.y), ot_host_from_q28(p.pose.th), ot_host_from_q20(p.vel[0]),
               ot_host_from_q20(p.vel[1]), ot_host_from_q20(p.vel[2]), ot_host_from_q20(p.acc[0]),
               ot_host_from_q20(p.acc[1]), ot_host_from_q20(p.acc[2]));
    }
    return 0;
}
