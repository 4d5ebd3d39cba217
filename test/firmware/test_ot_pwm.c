/* test_ot_pwm.c: the board layer's duty -> PWM mapping against round(|duty| * period) in double
 * precision, over odd periods, both signs, the 100 % clip of a lifted limit and the rails. */
#include "ot_test_util.h"
#include "ot_pwm.h"

static uint32_t expect_compare(int32_t duty, uint32_t period)
{
    const double c = floor(fabs((double)duty) * (double)period / 1048576.0 + 0.5);
    return (c > (double)period) ? period : (uint32_t)c;
}

static void test_matches_double_rounding(void **state)
{
    (void)state;
    static const uint32_t periods[] = { 1u, 3u, 4096u, 4199u, 8400u, 1u << 20 };
    uint64_t seed = 0x9E3779B97F4A7C15ull;
    for (unsigned p = 0; p < sizeof periods / sizeof periods[0]; p++) {
        for (int k = 0; k < 2001; k++) {
            q11_20_t duty[3];
            for (int i = 0; i < 3; i++) {
                duty[i] = (int32_t)(t_rand_u64(&seed) >> 32) >> (k % 13); /* all magnitudes */
            }
            ot_bridges_t b;
            ot_pwm_map_q20(duty, periods[p], &b);
            for (int i = 0; i < 3; i++) {
                assert_int_equal(b.compare[i], expect_compare(duty[i], periods[p]));
                assert_int_equal(b.direction[i], (duty[i] > 0) ? 1 : ((duty[i] < 0) ? -1 : 0));
            }
        }
    }
}

static void test_corners(void **state)
{
    (void)state;
    const q11_20_t one = OT_Q20_ONE;
    ot_bridges_t b;
    const q11_20_t full[3] = { one, -one, 0 };
    ot_pwm_map_q20(full, 4096u, &b);
    assert_int_equal(b.compare[0], 4096);
    assert_int_equal(b.compare[1], 4096);
    assert_int_equal(b.compare[2], 0);
    assert_int_equal(b.direction[0], 1);
    assert_int_equal(b.direction[1], -1);
    assert_int_equal(b.direction[2], 0);
    /* A lifted limit still stops at 100 % on the timer; the rails neither wrap nor overflow. */
    const q11_20_t rails[3] = { INT32_MAX, INT32_MIN, 3 * one };
    ot_pwm_map_q20(rails, 1u << 20, &b);
    assert_int_equal(b.compare[0], 1u << 20);
    assert_int_equal(b.compare[1], 1u << 20);
    assert_int_equal(b.compare[2], 1u << 20);
    assert_int_equal(b.direction[1], -1);
    /* Half a count rounds away from zero, one LSB of duty below it rounds down. */
    const q11_20_t half[3] = { one / 8192, -(one / 8192), one / 8192 - 1 };
    ot_pwm_map_q20(half, 4096u, &b);
    assert_int_equal(b.compare[0], 1);
    assert_int_equal(b.compare[1], 1);
    assert_int_equal(b.compare[2], 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_matches_double_rounding),
        cmocka_unit_test(test_corners),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
