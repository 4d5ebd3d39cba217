/* ot_csv.c: the small CSV reader shared by the host tools. */
#define _POSIX_C_SOURCE 200809L
#include "ot_csv.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define OT_HOST_PI 3.14159265358979323846

int ot_csv_next(ot_csv_t *csv, FILE *in)
{
    for (;;) {
        const ssize_t len = getline(&csv->line, &csv->cap, in);
        if (len < 0) {
            return 0;
        }
        csv->lineno++;
        char *s = csv->line;
        size_t n = (size_t)len;
        while ((n > 0u) && ((s[n - 1u] == '\n') || (s[n - 1u] == '\r'))) {
            s[--n] = '\0';
        }
        if (n == 0u) {
            continue;
        }
        csv->n = 0;
        for (char *p = s;;) {
            if (csv->n == OT_CSV_MAX_FIELDS) {
                /* the rest of the line as one more field: a count the callers report as wrong,
                 * and every field below n is still a string */
                csv->field[csv->n++] = p;
                break;
            }
            csv->field[csv->n++] = p;
            char *comma = strchr(p, ',');
            if (comma == NULL) {
                break;
            }
            *comma = '\0';
            p = comma + 1;
        }
        return 1;
    }
}

int ot_csv_double(const ot_csv_t *csv, int i, const char *name, double *out)
{
    const char *s = csv->field[i];
    char *end = NULL;
    errno = 0;
    const double v = strtod(s, &end);
    while ((end != NULL) && ((*end == ' ') || (*end == '\t'))) {
        end++;
    }
    if ((end == s) || (end == NULL) || (*end != '\0') || (errno == ERANGE) || !isfinite(v)) {
        fprintf(stderr, "error: line %ld: column '%s': not a finite number: '%s'\n", csv->lineno, name, s);
        return 0;
    }
    *out = v;
    return 1;
}

int ot_csv_q20(const ot_csv_t *csv, double v, const char *name, q11_20_t *out)
{
    const double scaled = v * (double)OT_Q20_ONE;
    if (!(fabs(scaled) < 2147483000.0)) {
        fprintf(stderr, "error: line %ld: column '%s': %g is outside the Q11.20 range (+-2048)\n",
                csv->lineno, name, v);
        return 0;
    }
    *out = (q11_20_t)llround(scaled);
    return 1;
}

q3_28_t ot_host_angle_q28(double rad)
{
    double w = fmod(rad + OT_HOST_PI, 2.0 * OT_HOST_PI);
    if (w < 0.0) {
        w += 2.0 * OT_HOST_PI;
    }
    w -= OT_HOST_PI;
    long long q = llround(w * (double)(1 << 28));
    if (q >= OT_PI_Q28) {
        q -= 2LL * OT_PI_Q28; /* keep [-pi, pi) after rounding */
    }
    return (q3_28_t)q;
}

double ot_host_from_q20(q11_20_t v)
{
    return (double)v / (double)OT_Q20_ONE;
}

double ot_host_from_q28(q3_28_t v)
{
    return (double)v / (double)(1 << 28);
}

int ot_csv_expect_header(const ot_csv_t *csv, const char *const *names, int n)
{
    int ok = (csv->n == n);
    for (int i = 0; ok && (i < n); i++) {
        ok = (strcmp(csv->field[i], names[i]) == 0);
    }
    if (!ok) {
        fprintf(stderr, "error: line %ld: expected the header row '", csv->lineno);
        for (int i = 0; i < n; i++) {
            fprintf(stderr, "%s%s", (i > 0) ? "," : "", names[i]);
        }
        fprintf(stderr, "'\n");
    }
    return ok;
}

void ot_csv_free(ot_csv_t *csv)
{
    free(csv->line);
    csv->line = NULL;
    csv->cap = 0;
}

int ot_arg_long(const char *flag, const char *text, long lo, long hi, long *out)
{
    char *end = NULL;
    errno = 0;
    const long v = strtol(text, &end, 10);
    if ((end == text) || (*end != '\0') || (errno == ERANGE) || (v < lo) || (v > hi)) {
        fprintf(stderr, "error: %s must be a whole number in %ld..%ld, got '%s'\n", flag, lo, hi, text);
        return 0;
    }
    *out = v;
    return 1;
}

int ot_arg_doubles(const char *flag, const char *text, double bound, double *out, int n)
{
    const char *p = text;
    for (int k = 0; k < n; k++) {
        char *end = NULL;
        errno = 0;
        out[k] = strtod(p, &end);
        const char want = (k + 1 < n) ? ',' : '\0';
        if ((end == p) || (*end != want) || (errno == ERANGE) || !isfinite(out[k])
            || !(fabs(out[k]) < bound)) {
            fprintf(stderr,
                    "error: %s needs %d comma-separated finite numbers below %g in magnitude, got '%s'\n",
                    flag, n, bound, text);
            return 0;
        }
        p = end + 1;
    }
    return 1;
}
