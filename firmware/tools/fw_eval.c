/* fw_eval.c: omnitrack-fw-eval, the golden-vector tool. Each CSV row of state and desired motion
 * goes through the fixed-point control step (the committed gains); u and duty come back as CSV. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ot_control.h"
#include "ot_csv.h"

static const char *const COLUMNS[] = {
    "x", "y", "th", "vx", "vy", "w", "xd", "yd", "thd", "vxd", "vyd", "wd", "axd", "ayd", "alphad", "robust",
};
#define NCOL ((int)(sizeof(COLUMNS) / sizeof(COLUMNS[0])))

static void usage(FILE *to)
{
    fprintf(to,
            "usage: omnitrack-fw-eval [--u-limit U] < rows.csv > u.csv\n"
            "Reads rows %s,... (SI units, robust 0 or 1) and writes u1,u2,u3,duty1,duty2,duty3:\n"
            "u is the unsaturated input of the fixed-point core, duty the saturated bridge command.\n",
            COLUMNS[0]);
}

static int parse_row(const ot_csv_t *csv, ot_control_in_q20_t *in, int *robust)
{
    double v[NCOL];
    if (csv->n != NCOL) {
        fprintf(stderr, "error: line %ld: expected %d fields, got %d\n", csv->lineno, NCOL, csv->n);
        return 0;
    }
    for (int i = 0; i < NCOL; i++) {
        if (!ot_csv_double(csv, i, COLUMNS[i], &v[i])) {
            return 0;
        }
    }
    int ok = ot_csv_q20(csv, v[0], "x", &in->x.x) && ot_csv_q20(csv, v[1], "y", &in->x.y)
             && ot_csv_q20(csv, v[3], "vx", &in->v[0]) && ot_csv_q20(csv, v[4], "vy", &in->v[1])
             && ot_csv_q20(csv, v[5], "w", &in->v[2]) && ot_csv_q20(csv, v[6], "xd", &in->d.pose.x)
             && ot_csv_q20(csv, v[7], "yd", &in->d.pose.y) && ot_csv_q20(csv, v[9], "vxd", &in->d.vel[0])
             && ot_csv_q20(csv, v[10], "vyd", &in->d.vel[1]) && ot_csv_q20(csv, v[11], "wd", &in->d.vel[2])
             && ot_csv_q20(csv, v[12], "axd", &in->d.acc[0]) && ot_csv_q20(csv, v[13], "ayd", &in->d.acc[1])
             && ot_csv_q20(csv, v[14], "alphad", &in->d.acc[2]);
    if (!ok) {
        return 0;
    }
    in->x.th = ot_host_angle_q28(v[2]);
    in->d.pose.th = ot_host_angle_q28(v[8]);
    if ((v[15] != 0.0) && (v[15] != 1.0)) {
        fprintf(stderr, "error: line %ld: column 'robust': must be 0 or 1, got '%s'\n", csv->lineno,
                csv->field[15]);
        return 0;
    }
    *robust = (v[15] == 1.0);
    return 1;
}

int main(int argc, char **argv)
{
    double u_limit = 1.0;
    for (int i = 1; i < argc; i++) {
        if ((strcmp(argv[i], "--u-limit") == 0) && (i + 1 < argc)) {
            char *end = NULL;
            u_limit = strtod(argv[++i], &end);
            /* the law's own range, (0, 2047] (ot_control_set_limit_q20), checked again below */
            if ((end == argv[i]) || (*end != '\0') || !(u_limit > 0.0) || !(u_limit <= 2047.0)) {
                fprintf(stderr, "error: --u-limit must be a number in (0, 2047]\n");
                return 2;
            }
        } else if ((strcmp(argv[i], "-h") == 0) || (strcmp(argv[i], "--help") == 0)) {
            usage(stdout);
            return 0;
        } else {
            fprintf(stderr, "error: unknown argument '%s'\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }

    ot_control_q20_t ctl;
    if (ot_control_init_q20(&ctl, &ot_gains_compiled) != OT_OK) {
        fprintf(stderr, "error: the compiled gains fail their range check\n");
        return 1;
    }
    if (ot_control_set_limit_q20(&ctl, (q11_20_t)(u_limit * OT_Q20_ONE + 0.5)) != OT_OK) {
        fprintf(stderr, "error: --u-limit %g is below one Q11.20 LSB (2^-20)\n", u_limit);
        return 2;
    }

    ot_csv_t csv = { 0 };
    int rc = 0;
    if (!ot_csv_next(&csv, stdin)) {
        fprintf(stderr, "error: line 1: empty input, expected the header row\n");
        return 1;
    }
    if (!ot_csv_expect_header(&csv, COLUMNS, NCOL)) {
        ot_csv_free(&csv);
        return 1;
    }
    printf("u1,u2,u3,duty1,duty2,duty3\n");
    while (ot_csv_next(&csv, stdin)) {
        ot_control_in_q20_t in;
        int robust = 0;
        if (!parse_row(&csv, &in, &robust)) {
            rc = 1;
            break;
        }
        ot_control_set_robust_q20(&ctl, robust);
        ot_control_out_q20_t out;
        if (ot_control_step_q20(&ctl, &in, &out) != OT_OK) {
            fprintf(stderr, "error: line %ld: the control step failed (status 0x%04x)\n", csv.lineno,
                    (unsigned)out.status);
            rc = 1;
            break;
        }
        printf("%.9f,%.9f,%.9f,%.9f,%.9f,%.9f\n", ot_host_from_q20(out.u[0]), ot_host_from_q20(out.u[1]),
               ot_host_from_q20(out.u[2]), ot_host_from_q20(out.duty[0]), ot_host_from_q20(out.duty[1]),
               ot_host_from_q20(out.duty[2]));
    }
    ot_csv_free(&csv);
    return rc;
}
