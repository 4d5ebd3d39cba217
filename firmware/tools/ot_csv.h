/* ot_csv.h: host-side CSV reading and real <-> fixed-point conversion for the firmware tools.
 * Formats: converts doubles to Q11.20 and Q3.28 (rounded to nearest) and back; host only. */
#ifndef OT_CSV_H
#define OT_CSV_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "ot_types.h"

#define OT_CSV_MAX_FIELDS 32

/* One CSV line split in place into fields. */
typedef struct {
    char *line; /* owned buffer (getline) */
    size_t cap;
    char *field[OT_CSV_MAX_FIELDS + 1]; /* one more: the rest of a line with too many */
    int n;
    long lineno; /* 1-based line number of the last line read */
} ot_csv_t;

/* Reads the next non-empty line; returns 1 on a line, 0 at end of file. */
int ot_csv_next(ot_csv_t *csv, FILE *in);

/* Parses field i as a finite double; on failure prints "error: line N: ..." naming the column
 * and returns 0. */
int ot_csv_double(const ot_csv_t *csv, int i, const char *name, double *out);

/* Real -> Q11.20 / Q3.28 with range checks; on failure prints an error naming the line. */
int ot_csv_q20(const ot_csv_t *csv, double v, const char *name, q11_20_t *out);

/* An angle in rad, wrapped to [-pi, pi) in double, then to Q3.28. */
q3_28_t ot_host_angle_q28(double rad);

/* Q11.20 and Q3.28 back to double. */
double ot_host_from_q20(q11_20_t v);
double ot_host_from_q28(q3_28_t v);

/* Checks that the current line is exactly the expected header; prints an error otherwise. */
int ot_csv_expect_header(const ot_csv_t *csv, const char *const *names, int n);

void ot_csv_free(ot_csv_t *csv);

/* A whole decimal number in [lo, hi] for a flag, all of the text; else an error naming the flag
 * and 0. */
int ot_arg_long(const char *flag, const char *text, long lo, long hi, long *out);

/* n comma-separated finite numbers, each of magnitude below `bound`, for a flag; else an error
 * naming the flag and 0. */
int ot_arg_doubles(const char *flag, const char *text, double bound, double *out, int n);

#endif /* OT_CSV_H */
