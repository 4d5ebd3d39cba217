/* fuzz_csv.c: libFuzzer harness: the host tools' CSV reader on any input, each field parsed as
 * a number and converted to Q11.20, as omnitrack-fw-eval reads its rows. */
#define _POSIX_C_SOURCE 200809L
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "ot_csv.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size == 0u) {
        return 0;
    }
    FILE *in = fmemopen((void *)(uintptr_t)data, size, "r");
    if (in == NULL) {
        return 0;
    }
    FILE *null = fopen("/dev/null", "w");
    FILE *saved = stderr;
    if (null != NULL) {
        stderr = null; /* the reader's error lines are not what is under test */
    }
    static const char *const cols[3] = { "a", "b", "c" };
    ot_csv_t csv = { 0 };
    if (ot_csv_next(&csv, in)) {
        (void)ot_csv_expect_header(&csv, cols, 3);
        while (ot_csv_next(&csv, in)) {
            for (int i = 0; i < csv.n; i++) {
                double v;
                q11_20_t q;
                if (ot_csv_double(&csv, i, "x", &v)) {
                    (void)ot_csv_q20(&csv, v, "x", &q);
                    (void)ot_host_angle_q28(v);
                }
            }
        }
    }
    ot_csv_free(&csv);
    stderr = saved;
    if (null != NULL) {
        fclose(null);
    }
    fclose(in);
    return 0;
}
