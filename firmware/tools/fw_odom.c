/* fw_odom.c: omnitrack-fw-odom feeds raw encoder counter readings, one row per control period,
 * through the core's odometry and writes the pose and velocity estimate after each. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ot_csv.h"
#include "ot_odometry.h"

static void usage(FILE *to)
{
    fprintf(to, "usage: omnitrack-fw-odom [--bits 16|32] [--window N] [--x0 X,Y,TH] < counts.csv\n"
                "counts.csv: header c1,c2,c3; each row the raw counter values (taken modulo 2^bits).\n"
                "Writes x,y,th,vx,vy,w after each row; the first row primes the counters.\n");
}

int main(int argc, char **argv)
{
    long bits = 32;
    long window = 4;
    double x0[3] = { 0.0, 0.0, 0.0 };
    for (int i = 1; i < argc; i++) {
        const char *val = (i + 1 < argc) ? argv[i + 1] : NULL;
        if ((strcmp(argv[i], "--bits") == 0) && (val != NULL)) {
            if (!ot_arg_long("--bits", val, 16, 32, &bits)) {
                return 2;
            }
        } else if ((strcmp(argv[i], "--window") == 0) && (val != NULL)) {
            if (!ot_arg_long("--window", val, 1, (long)OT_ODOM_WINDOW_MAX, &window)) {
                return 2;
            }
        } else if ((strcmp(argv[i], "--x0") == 0) && (val != NULL)) {
            /* the pose must fit Q11.20 */
            if (!ot_arg_doubles("--x0", val, 2047.0, x0, 3)) {
                return 2;
            }
        } else if ((strcmp(argv[i], "-h") == 0) || (strcmp(argv[i], "--help") == 0)) {
            usage(stdout);
            return 0;
        } else {
            fprintf(stderr, "error: bad argument '%s'\n", argv[i]);
            usage(stderr);
            return 2;
        }
        i++;
    }
    if ((bits != 16) && (bits != 32)) {
        fprintf(stderr, "error: --bits must be 16 or 32\n");
        return 2;
    }
    ot_odom_t odom;
    if (ot_odom_init(&odom, &ot_gains_compiled, (uint8_t)window) != OT_OK) {
        fprintf(stderr, "error: --window must lie in 1..%u\n", (unsigned)OT_ODOM_WINDOW_MAX);
        return 2;
    }
    ot_pose_q_t p0 = { (q11_20_t)llround(x0[0] * OT_Q20_ONE), (q11_20_t)llround(x0[1] * OT_Q20_ONE),
                       ot_host_angle_q28(x0[2]) };
    ot_odom_reset(&odom, &p0);

    static const char *const cols[3] = { "c1", "c2", "c3" };
    ot_csv_t csv = { 0 };
    if (!ot_csv_next(&csv, stdin) || !ot_csv_expect_header(&csv, cols, 3)) {
        ot_csv_free(&csv);
        return 1;
    }
    int rc = 0;
    printf("x,y,th,vx,vy,w,status\n");
    while (ot_csv_next(&csv, stdin)) {
        long long c[3];
        int ok = (csv.n == 3);
        for (int i = 0; ok && (i < 3); i++) {
            char *end = NULL;
            c[i] = strtoll(csv.field[i], &end, 10);
            ok = (end != csv.field[i]) && (*end == '\0');
        }
        if (!ok) {
            fprintf(stderr, "error: line %ld: expected three integer counts\n", csv.lineno);
            rc = 1;
            break;
        }
        ot_err_t err;
        if (bits == 16) {
            const uint16_t w16[3] = { (uint16_t)c[0], (uint16_t)c[1], (uint16_t)c[2] };
            err = ot_odom_update_u16(&odom, w16);
        } else {
            const uint32_t w32[3] = { (uint32_t)c[0], (uint32_t)c[1], (uint32_t)c[2] };
            err = ot_odom_update_u32(&odom, w32);
        }
        ot_pose_q_t p;
        q11_20_t v[3];
        ot_odom_pose_q20(&odom, &p);
        ot_odom_velocity_q20(&odom, v);
        printf("%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%d\n", ot_host_from_q20(p.x), ot_host_from_q20(p.y),
               ot_host_from_q28(p.th), ot_host_from_q20(v[0]), ot_host_from_q20(v[1]), ot_host_from_q20(v[2]),
               (int)err);
    }
    ot_csv_free(&csv);
    return rc;
}
