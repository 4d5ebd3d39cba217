/* test_ot_trig.c: sine/cosine and atan2 against libm, and angle wrapping at +-pi. */
#include "ot_test_util.h"
#include "ot_trig.h"

#define LSB30 (1.0 / 1073741824.0)

static void test_sincos_against_libm(void **state)
{
    (void)state;
    double worst = 0.0;
    /* Every turn value on a fine odd-step grid, plus the segment edges of the table. */
    for (uint64_t t = 0; t < (1ull << 32); t += 104729u) {
        q1_30_t s;
        q1_30_t c;
        ot_sincos_turn_q30((uq0_32_t)t, &s, &c);
        const double a = 2.0 * T_PI * (double)t / 4294967296.0;
        worst = fmax(worst, fmax(fabs(t_q30(s) - sin(a)), fabs(t_q30(c) - cos(a))));
    }
    for (uint32_t k = 0; k < 512u; k++) {
        q1_30_t s;
        q1_30_t c;
        const uint32_t t = k << 23;
        ot_sincos_turn_q30(t, &s, &c);
        const double a = 2.0 * T_PI * (double)t / 4294967296.0;
        worst = fmax(worst, fmax(fabs(t_q30(s) - sin(a)), fabs(t_q30(c) - cos(a))));
        assert_true((s <= (1 << 30)) && (s >= -(1 << 30)) && (c <= (1 << 30)) && (c >= -(1 << 30)));
    }
    print_message("sin/cos: worst error %.2f LSB of Q1.30\n", worst / LSB30);
    assert_true(worst <= 3.0 * LSB30);
}

static void test_sincos_of_radians_any_range(void **state)
{
    (void)state;
    /* Q3.28 covers +-8 rad: unwrapped angles must give the same sine as their wrapped value. */
    for (double a = -7.99; a < 7.99; a += 0.0137) {
        q1_30_t s;
        q1_30_t c;
        ot_sincos_q30(t_to_q28(a), &s, &c);
        const double aq = t_q28(t_to_q28(a));
        assert_true(fabs(t_q30(s) - sin(aq)) <= 4.0 * LSB30);
        assert_true(fabs(t_q30(c) - cos(aq)) <= 4.0 * LSB30);
    }
    q1_30_t s;
    q1_30_t c;
    ot_sincos_q30(INT32_MIN, &s, &c);
    assert_true(fabs(t_q30(s) - sin(-8.0)) <= 4.0 * LSB30);
    ot_sincos_q30(INT32_MAX, &s, &c);
    assert_true(fabs(t_q30(c) - cos(t_q28(INT32_MAX))) <= 4.0 * LSB30);
}

static void test_wrap_at_plus_minus_pi(void **state)
{
    (void)state;
    /* OT_PI_Q28 is pi rounded up (by 0.47 LSB), so it lies just past +pi and wraps to just past
     * -pi; -OT_PI_Q28 lies just past -pi and wraps to just below +pi. Around both ends the
     * result is the real wrap to within one LSB, and always inside [-OT_PI_Q28, OT_PI_Q28). */
    for (int32_t k = -4; k <= 4; k++) {
        const int32_t ends[2] = { OT_PI_Q28 + k, -OT_PI_Q28 + k };
        for (int e = 0; e < 2; e++) {
            const q3_28_t w = ot_wrap_q28(ends[e]);
            assert_true((w >= -OT_PI_Q28) && (w < OT_PI_Q28));
            const double real = t_wrap(t_q28(ends[e]));
            assert_true(fabs(t_wrap(t_q28(w) - real)) <= 1.0 / 268435456.0);
            assert_true(fabs(t_q28(w) - real) <= 1.0 / 268435456.0 || fabs(fabs(real) - T_PI) < 3e-9);
        }
    }
    assert_true(ot_wrap_q28(OT_PI_Q28) < 0);  /* past +pi: the negative end */
    assert_true(ot_wrap_q28(-OT_PI_Q28) > 0); /* past -pi: the positive end */
    assert_int_equal(ot_wrap_q28(OT_PI_Q28 - 2), OT_PI_Q28 - 2);
    assert_int_equal(ot_wrap_q28(-OT_PI_Q28 + 2), -OT_PI_Q28 + 2);
    assert_int_equal(ot_wrap_q28(0), 0);
    assert_true(ot_turn_to_rad_q28(0x80000000u) <= -OT_PI_Q28 + 1); /* half a turn: the bottom */
    assert_true(ot_turn_to_rad_q28(0x7FFFFFFFu) >= OT_PI_Q28 - 2);
    for (double a = -7.99; a < 7.99; a += 0.00731) {
        const q3_28_t w = ot_wrap_q28(t_to_q28(a));
        assert_true((w >= -OT_PI_Q28) && (w < OT_PI_Q28));
        const double d = t_q28(w) - t_wrap(t_q28(t_to_q28(a)));
        assert_true(fabs(t_wrap(d)) <= 2.0 / 268435456.0);
    }
    assert_true(fabs(t_q28(ot_wrap_q28(INT32_MAX)) - t_wrap(8.0)) < 1e-8);
    assert_true(fabs(t_q28(ot_wrap_q28(INT32_MIN)) - t_wrap(-8.0)) < 1e-8);
}

static void test_turn_conversion_other_formats(void **state)
{
    (void)state;
    /* 2048 rad in Q11.20 is 325.95 turns; only the fraction survives. */
    const double a = 2047.5;
    const uq0_32_t t = ot_rad_to_turn_i32(t_to_q20(a), 20);
    const double expect = fmod(a / (2.0 * T_PI), 1.0) * 4294967296.0;
    assert_true(fabs((double)t - expect) < 4096.0); /* Q11.20 input resolution: 1e-6 rad */
    assert_true(ot_rad_to_turn_i32(t_to_q28(T_PI / 2.0), 28) - 0x40000000u + 2u <= 4u);
}

static void test_atan2_all_quadrants(void **state)
{
    (void)state;
    double worst = 0.0;
    for (double a = -T_PI; a < T_PI; a += 0.00173) {
        for (int mag = 0; mag < 4; mag++) {
            const double r = (mag == 0) ? 3.0 : (mag == 1) ? 1e3 : (mag == 2) ? 2e5 : 2.1e9;
            const int32_t y = (int32_t)llround(r * sin(a));
            const int32_t x = (int32_t)llround(r * cos(a));
            if ((x == 0) && (y == 0)) {
                continue;
            }
            const double err = fabs(t_wrap(t_q28(ot_atan2_q28(y, x)) - atan2((double)y, (double)x)));
            if (mag >= 2) {
                worst = fmax(worst, err);
            }
            assert_true(err <= 2e-8 + 1.0 / r);
        }
    }
    print_message("atan2: worst error %.2e rad\n", worst);
    assert_true(worst <= 2e-8);
}

static void test_atan2_axes_and_corners(void **state)
{
    (void)state;
    assert_int_equal(ot_atan2_q28(0, 0), 0);
    assert_true(abs(ot_atan2_q28(0, 5)) <= 4);
    assert_true(abs(ot_atan2_q28(5, 0) - (OT_PI_Q28 / 2)) <= 8);
    assert_true(abs(ot_atan2_q28(-5, 0) + (OT_PI_Q28 / 2)) <= 8);
    assert_true(ot_atan2_q28(0, -5) <= -OT_PI_Q28 + 2); /* [-pi, pi): +pi is -pi */
    /* Just either side of the cut at pi: the right angle modulo 2 pi, inside the range. */
    assert_true(fabs(t_wrap(t_q28(ot_atan2_q28(-1, -INT32_MAX)) - atan2(-1.0, -(double)INT32_MAX))) < 1e-8);
    assert_true(fabs(t_wrap(t_q28(ot_atan2_q28(1, -INT32_MAX)) - atan2(1.0, -(double)INT32_MAX))) < 1e-8);
    assert_true(ot_atan2_q28(1, -INT32_MAX) < OT_PI_Q28);
    const q3_28_t q = ot_atan2_q28(INT32_MIN, INT32_MIN); /* -3 pi / 4 */
    assert_true(fabs(t_q28(q) + 0.75 * T_PI) < 2e-8);
    assert_true(fabs(t_q28(ot_atan2_q28(INT32_MAX, INT32_MIN)) - 0.75 * T_PI) < 2e-8);
    assert_true(fabs(t_q28(ot_atan2_q28(1, 1)) - 0.25 * T_PI) < 2e-8);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sincos_against_libm),   cmocka_unit_test(test_sincos_of_radians_any_range),
        cmocka_unit_test(test_wrap_at_plus_minus_pi), cmocka_unit_test(test_turn_conversion_other_formats),
        cmocka_unit_test(test_atan2_all_quadrants),   cmocka_unit_test(test_atan2_axes_and_corners),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
