/* test_ot_lcm_check.c: the generated shape check of the LCM messages (ot_lcm_check.h), which the
 * LCM and SIL links and the plant run before lcm-gen's decoders: a path passes with every count
 * the firmware holds and no other (the wrapped counts of issue 21 among them), a message passes
 * only at exactly its size, strings need a length of 1 or more and their one NUL at the end.
 * Every message is checked in a heap copy of its exact size, so ASan sees a read past it. */
#include <stdlib.h>
#include <string.h>

#include "ot_test_util.h"
#include "ot_lcm_check.h"
#include "ot_protocol.h"

#define WORDS_PER_SEGMENT (1u + 3u * OT_PATH_COEFFS)

typedef struct {
    uint8_t b[4096];
    size_t n;
} msg_t;

typedef int (*check_fn)(const void *buf, size_t len);

/* Big-endian, as LCM writes it. */
static void put(msg_t *m, uint64_t v, unsigned bytes)
{
    for (unsigned k = 0; k < bytes; k++) {
        m->b[m->n++] = (uint8_t)(v >> (8u * (bytes - 1u - k)));
    }
}

static void put_zeros(msg_t *m, size_t n)
{
    memset(m->b + m->n, 0, n);
    m->n += n;
}

/* The check on the first n bytes of m, copied to a buffer of exactly n bytes. */
static int check_first(check_fn fn, const msg_t *m, size_t n)
{
    uint8_t *copy = malloc((n > 0u) ? n : 1u);
    assert_non_null(copy);
    memcpy(copy, m->b, n);
    const int ok = fn(copy, n);
    free(copy);
    return ok;
}

static int check(check_fn fn, const msg_t *m)
{
    return check_first(fn, m, m->n);
}

/* path_t: utime, session, the count, then `segments` segments' words. */
static void path(msg_t *m, int32_t count, unsigned segments)
{
    m->n = 0;
    put(m, OT_LCM_FINGERPRINT_path_t, 8u);
    put(m, 1u, 8u);
    put(m, 2u, 8u);
    put(m, (uint32_t)count, 4u);
    for (unsigned k = 0; k < segments * WORDS_PER_SEGMENT; k++) {
        put(m, k, 4u);
    }
}

/* run_control_t with the scenario's length field and bytes as given. */
static void run(msg_t *m, int32_t len, const char *bytes, size_t n)
{
    m->n = 0;
    put(m, OT_LCM_FINGERPRINT_run_control_t, 8u);
    put(m, 1u, 8u);
    put(m, 2u, 8u);
    put(m, 1u, 1u); /* command */
    put(m, (uint32_t)len, 4u);
    memcpy(m->b + m->n, bytes, n);
    m->n += n;
    put_zeros(m, 1u + 1u + 8u + 8u + 8u + 24u + 4u + 1u); /* robust .. time_scaling */
}

static void test_a_path_passes_with_every_count_the_firmware_holds(void **state)
{
    (void)state;
    static msg_t m;
    for (unsigned n = 0; n <= OT_PATH_MAX_SEGMENTS; n++) {
        path(&m, (int32_t)n, n);
        assert_int_equal(check(ot_lcm_check_path_t, &m), 1);
    }
}

static void test_wrapped_and_out_of_bound_counts_are_refused(void **state)
{
    (void)state;
    static msg_t m;
    const int32_t counts[] = { INT32_MAX, 1 << 30, -1, INT32_MIN, (int32_t)OT_PATH_MAX_SEGMENTS + 1 };
    for (unsigned k = 0; k < sizeof counts / sizeof counts[0]; k++) {
        path(&m, counts[k], 0u);
        put_zeros(&m, 56u); /* the 84-byte message of issue 21 */
        assert_int_equal(m.n, 84u);
        assert_int_equal(check(ot_lcm_check_path_t, &m), 0);
    }
    /* one past the bound with all of its segments: the bytes add up, the count does not */
    path(&m, (int32_t)OT_PATH_MAX_SEGMENTS + 1, OT_PATH_MAX_SEGMENTS + 1u);
    assert_int_equal(check(ot_lcm_check_path_t, &m), 0);
}

static void test_a_message_passes_only_at_exactly_its_size(void **state)
{
    (void)state;
    static msg_t m;
    path(&m, 2, 2u);
    assert_int_equal(check(ot_lcm_check_path_t, &m), 1);
    for (size_t n = 0; n < m.n; n++) {
        assert_int_equal(check_first(ot_lcm_check_path_t, &m, n), 0); /* cut anywhere */
    }
    put_zeros(&m, 1u);
    assert_int_equal(check(ot_lcm_check_path_t, &m), 0); /* a byte too many */
    m.n = 0;
    put(&m, OT_LCM_FINGERPRINT_sensors_t, 8u);
    put_zeros(&m, 8u + 8u + 4u + 12u);
    assert_int_equal(check(ot_lcm_check_sensors_t, &m), 1);
    assert_int_equal(check_first(ot_lcm_check_sensors_t, &m, m.n - 1u), 0);
}

static void test_the_fingerprint_must_be_the_types(void **state)
{
    (void)state;
    static msg_t m;
    path(&m, 1, 1u);
    assert_int_equal(check(ot_lcm_check_path_t, &m), 1);
    m.b[7] ^= 1u;
    assert_int_equal(check(ot_lcm_check_path_t, &m), 0);
    assert_int_equal(ot_lcm_check_path_t(NULL, 0u), 0);
    assert_int_equal(ot_lcm_check_path_t(NULL, 100u), 0);
}

static void test_a_string_needs_its_length_and_its_one_nul(void **state)
{
    (void)state;
    static msg_t m;
    run(&m, 5, "rose", 5u);
    assert_int_equal(check(ot_lcm_check_run_control_t, &m), 1);
    run(&m, 1, "", 1u);
    assert_int_equal(check(ot_lcm_check_run_control_t, &m), 1); /* the empty string */
    const int32_t lengths[] = { 0, -1, INT32_MIN, INT32_MAX, 1 << 30, 60 };
    for (unsigned k = 0; k < sizeof lengths / sizeof lengths[0]; k++) {
        run(&m, lengths[k], "rose", 5u);
        assert_int_equal(check(ot_lcm_check_run_control_t, &m), 0);
    }
    run(&m, 4, "rose", 4u); /* no NUL */
    assert_int_equal(check(ot_lcm_check_run_control_t, &m), 0);
    run(&m, 5, "ro\0e", 5u); /* a NUL inside: the C decoder would keep less than it read */
    assert_int_equal(check(ot_lcm_check_run_control_t, &m), 0);
}

static void test_bench_info_bounds_its_path_as_path_t_does(void **state)
{
    (void)state;
    static msg_t m;
    const int32_t counts[] = { 0,         1, (int32_t)OT_PATH_MAX_SEGMENTS, (int32_t)OT_PATH_MAX_SEGMENTS + 1,
                               INT32_MAX, -1 };
    for (unsigned k = 0; k < sizeof counts / sizeof counts[0]; k++) {
        const int32_t n = counts[k];
        const unsigned have = ((n >= 0) && (n <= (int32_t)OT_PATH_MAX_SEGMENTS + 1)) ? (unsigned)n : 0u;
        m.n = 0;
        put(&m, OT_LCM_FINGERPRINT_bench_info_t, 8u);
        put_zeros(&m, 16u);
        for (unsigned s = 0; s < 3u; s++) { /* scenario, controller, plant: empty */
            put(&m, 1u, 4u);
            put_zeros(&m, 1u);
        }
        put_zeros(&m, 4u + 4u + 8u + 8u + 72u + 8u + 1u + 16u + 8u * 4u + 4u);
        for (unsigned s = 0; s < 2u; s++) { /* firmware_options, robot_sha256: empty */
            put(&m, 1u, 4u);
            put_zeros(&m, 1u);
        }
        put_zeros(&m, 1u + 8u + 1u);
        put(&m, (uint32_t)n, 4u);
        put_zeros(&m, (size_t)have * 8u * 13u); /* duration, then 6 x and 6 y per segment */
        const int ok = (n >= 0) && (n <= (int32_t)OT_PATH_MAX_SEGMENTS);
        assert_int_equal(check(ot_lcm_check_bench_info_t, &m), ok);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_a_path_passes_with_every_count_the_firmware_holds),
        cmocka_unit_test(test_wrapped_and_out_of_bound_counts_are_refused),
        cmocka_unit_test(test_a_message_passes_only_at_exactly_its_size),
        cmocka_unit_test(test_the_fingerprint_must_be_the_types),
        cmocka_unit_test(test_a_string_needs_its_length_and_its_one_nul),
        cmocka_unit_test(test_bench_info_bounds_its_path_as_path_t_does),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
