/* test_ot_kinematics.c: Eq. (1) in fixed point against K_C^T(theta) written out in double. */
#include "ot_test_util.h"
#include "ot_kinematics.h"

/* Eq. (1) as printed: rows (-sin(th + pi/3), cos(th + pi/3), l), (sin th, -cos th, l),
 * (-sin(th - pi/3), cos(th - pi/3), l); l from the compiled K_C^T(0). */
static void eq1(double th, const double xd[3], double v[3])
{
    const double l = t_frac(ot_gains_compiled.kin[0][2], ot_gains_compiled.kin_frac);
    v[0] = -sin(th + T_PI / 3) * xd[0] + cos(th + T_PI / 3) * xd[1] + l * xd[2];
    v[1] = sin(th) * xd[0] - cos(th) * xd[1] + l * xd[2];
    v[2] = -sin(th - T_PI / 3) * xd[0] + cos(th - T_PI / 3) * xd[1] + l * xd[2];
}

static void test_body_to_wheel_matches_eq1(void **state)
{
    (void)state;
    uint64_t s = 11;
    double worst = 0.0;
    for (int k = 0; k < 20000; k++) {
        const double th = t_uniform(&s, -T_PI, T_PI);
        const double xd[3] = { t_uniform(&s, -2, 2), t_uniform(&s, -2, 2), t_uniform(&s, -3, 3) };
        const q11_20_t xq[3] = { t_to_q20(xd[0]), t_to_q20(xd[1]), t_to_q20(xd[2]) };
        q11_20_t vq[3];
        double v[3];
        ot_kin_body_to_wheel_q20(&ot_gains_compiled, t_to_q28(th), xq, vq);
        eq1(th, xd, v);
        for (int i = 0; i < 3; i++) {
            worst = fmax(worst, fabs(t_q20(vq[i]) - v[i]));
        }
    }
    print_message("Eq. (1): worst error %.2f LSB\n", worst * 1048576.0);
    assert_true(worst <= 4.0 / 1048576.0);
}

static void test_round_trip(void **state)
{
    (void)state;
    uint64_t s = 12;
    for (int k = 0; k < 5000; k++) {
        const q3_28_t th = t_to_q28(t_uniform(&s, -T_PI, T_PI));
        const q11_20_t xq[3] = { t_to_q20(t_uniform(&s, -2, 2)), t_to_q20(t_uniform(&s, -2, 2)),
                                 t_to_q20(t_uniform(&s, -3, 3)) };
        q11_20_t v[3];
        q11_20_t back[3];
        ot_kin_body_to_wheel_q20(&ot_gains_compiled, th, xq, v);
        ot_kin_wheel_to_body_q20(&ot_gains_compiled, th, v, back);
        for (int i = 0; i < 3; i++) {
            assert_true(abs(back[i] - xq[i]) <= 6);
        }
    }
}

static void test_rotation_saturates(void **state)
{
    (void)state;
    const int32_t in[3] = { INT32_MAX, INT32_MAX, 5 };
    int32_t out[3];
    /* 45 degrees: (x - y) / sqrt 2 = 0 and (x + y) / sqrt 2 overflows, so it saturates. */
    ot_rotz_vec3_i32(759250125, 759250125, in, out);
    assert_true(abs(out[0]) <= 1);
    assert_int_equal(out[1], INT32_MAX);
    assert_int_equal(out[2], 5);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_body_to_wheel_matches_eq1),
        cmocka_unit_test(test_round_trip),
        cmocka_unit_test(test_rotation_saturates),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
