/* test_ot_odometry.c: counter wrap-around for 16- and 32-bit counters, straight-line and
 * pure-rotation motion against geometry, and the error paths. */
#include "ot_test_util.h"
#include "ot_kinematics.h"
#include "ot_odometry.h"

static double m_per_count(void)
{
    return t_frac(*ot_gains_compiled.wheel_m_per_count, ot_gains_compiled.wheel_frac);
}

/* Counts per period that move the robot by body displacement d (m, m, rad) per period. */
static void counts_for(const double d[3], double c[3])
{
    for (int i = 0; i < 3; i++) {
        double v = 0;
        for (int j = 0; j < 3; j++) {
            v += t_m3(ot_gains_compiled.kin, ot_gains_compiled.kin_frac, i, j) * d[j];
        }
        c[i] = v / m_per_count();
    }
}

static void run_u32(ot_odom_t *o, uint32_t start, const int32_t step[3], int n)
{
    uint32_t c[3] = { start, start, start };
    assert_int_equal(ot_odom_update_u32(o, c), OT_OK);
    for (int k = 0; k < n; k++) {
        for (int i = 0; i < 3; i++) {
            c[i] += (uint32_t)step[i];
        } /* unsigned: wraps */
        assert_int_equal(ot_odom_update_u32(o, c), OT_OK);
    }
}

static void test_32bit_wrap_is_invisible(void **state)
{
    (void)state;
    const int32_t step[3] = { 137, -251, 59 };
    ot_odom_t a;
    ot_odom_t b;
    assert_int_equal(ot_odom_init(&a, &ot_gains_compiled, 4), OT_OK);
    assert_int_equal(ot_odom_init(&b, &ot_gains_compiled, 4), OT_OK);
    run_u32(&a, 1000000u, step, 3000);
    run_u32(&b, 0xFFFFFFFFu - 150000u, step, 3000); /* crosses 0 on the way */
    ot_odom_t c;
    assert_int_equal(ot_odom_init(&c, &ot_gains_compiled, 4), OT_OK);
    run_u32(&c, 0x7FFFFFFFu - 200000u, step, 3000); /* crosses 2^31 (int32 sign) */
    ot_pose_q_t pa;
    ot_pose_q_t pb;
    ot_pose_q_t pc;
    ot_odom_pose_q20(&a, &pa);
    ot_odom_pose_q20(&b, &pb);
    ot_odom_pose_q20(&c, &pc);
    assert_int_equal(pa.x, pb.x);
    assert_int_equal(pa.y, pb.y);
    assert_int_equal(pa.th, pb.th);
    assert_int_equal(pa.x, pc.x);
    assert_int_equal(pa.th, pc.th);
    assert_true(abs(pa.x) + abs(pa.y) > 1000); /* it moved */
}

static void test_16bit_wrap_and_largest_step(void **state)
{
    (void)state;
    ot_odom_t a;
    ot_odom_t b;
    assert_int_equal(ot_odom_init(&a, &ot_gains_compiled, 1), OT_OK);
    assert_int_equal(ot_odom_init(&b, &ot_gains_compiled, 1), OT_OK);
    /* +32767 is the largest forward step half the 16-bit range allows; -32768 the largest back. */
    const int32_t steps[3] = { 32767, -32768, 1 };
    uint16_t c16[3] = { 65530u, 3u, 32768u };
    uint32_t c32[3] = { 65530u, 3u, 32768u };
    assert_int_equal(ot_odom_update_u16(&a, c16), OT_OK);
    assert_int_equal(ot_odom_update_u32(&b, c32), OT_OK);
    for (int k = 0; k < 7; k++) {
        for (int i = 0; i < 3; i++) {
            c16[i] = (uint16_t)(c16[i] + (uint16_t)steps[i]);
            c32[i] += (uint32_t)steps[i];
        }
        assert_int_equal(ot_odom_update_u16(&a, c16), OT_OK);
        assert_int_equal(ot_odom_update_u32(&b, c32), OT_OK);
    }
    ot_pose_q_t pa;
    ot_pose_q_t pb;
    ot_odom_pose_q20(&a, &pa);
    ot_odom_pose_q20(&b, &pb);
    assert_int_equal(pa.x, pb.x);
    assert_int_equal(pa.y, pb.y);
    assert_int_equal(pa.th, pb.th);
    assert_true(abs(pa.x) + abs(pa.y) > 1000);
}

static void test_straight_line_and_rotation(void **state)
{
    (void)state;
    /* 0.5 m/s along body x for 2 s at a heading of 0.7 rad, from (1, 2). */
    const double dt = ot_gains_compiled.control_period_us * 1e-6;
    const double d[3] = { 0.5 * dt, 0.0, 0.0 };
    double c[3];
    counts_for(d, c);
    ot_odom_t o;
    assert_int_equal(ot_odom_init(&o, &ot_gains_compiled, 8), OT_OK);
    const ot_pose_q_t x0 = { t_to_q20(1.0), t_to_q20(2.0), t_to_q28(0.7) };
    ot_odom_reset(&o, &x0);
    const int n = (int)(2.0 / dt);
    uint32_t cnt[3] = { 0, 0, 0 };
    assert_int_equal(ot_odom_update_u32(&o, cnt), OT_OK);
    for (int k = 1; k <= n; k++) {
        for (int i = 0; i < 3; i++) {
            cnt[i] = (uint32_t)(int32_t)floor(c[i] * k);
        }
        assert_int_equal(ot_odom_update_u32(&o, cnt), OT_OK);
    }
    ot_pose_q_t p;
    q11_20_t v[3];
    ot_odom_pose_q20(&o, &p);
    ot_odom_velocity_q20(&o, v);
    assert_true(fabs(t_q20(p.x) - (1.0 + cos(0.7))) < 1e-4);
    assert_true(fabs(t_q20(p.y) - (2.0 + sin(0.7))) < 1e-4);
    assert_true(fabs(t_q28(p.th) - 0.7) < 1e-4);
    assert_true(fabs(t_q20(v[0]) - 0.5 * cos(0.7)) < 5e-3);
    assert_true(fabs(t_q20(v[1]) - 0.5 * sin(0.7)) < 5e-3);

    /* Spin in place at 3 rad/s for 3 s: 9 rad, the heading passes +-pi and stays wrapped. */
    const double r[3] = { 0.0, 0.0, 3.0 * dt };
    counts_for(r, c);
    for (int i = 0; i < 3; i++) {
        cnt[i] = 0;
    }
    ot_odom_reset(&o, &x0);
    assert_int_equal(ot_odom_update_u32(&o, cnt), OT_OK);
    for (int k = 1; k <= (int)(3.0 / dt); k++) {
        for (int i = 0; i < 3; i++) {
            cnt[i] = (uint32_t)(int32_t)floor(c[i] * k);
        }
        assert_int_equal(ot_odom_update_u32(&o, cnt), OT_OK);
        ot_odom_pose_q20(&o, &p);
        assert_true((p.th >= -OT_PI_Q28) && (p.th < OT_PI_Q28));
    }
    ot_odom_velocity_q20(&o, v);
    assert_true(fabs(t_wrap(t_q28(p.th) - (0.7 + 9.0))) < 1e-4);
    assert_true(fabs(t_q20(p.x) - 1.0) < 1e-5);
    assert_true(fabs(t_q20(p.y) - 2.0) < 1e-5);
    assert_true(fabs(t_q20(v[2]) - 3.0) < 5e-3);
}

static void test_errors(void **state)
{
    (void)state;
    ot_odom_t o;
    assert_int_equal(ot_odom_init(NULL, &ot_gains_compiled, 4), OT_ERR_ARG);
    assert_int_equal(ot_odom_init(&o, NULL, 4), OT_ERR_ARG);
    assert_int_equal(ot_odom_init(&o, &ot_gains_compiled, 0), OT_ERR_ARG);
    assert_int_equal(ot_odom_init(&o, &ot_gains_compiled, OT_ODOM_WINDOW_MAX + 1), OT_ERR_ARG);
    assert_int_equal(ot_odom_init(&o, &ot_gains_compiled, OT_ODOM_WINDOW_MAX), OT_OK);
    assert_int_equal(ot_odom_update_u32(&o, NULL), OT_ERR_ARG);
    /* A jump of 2^30 counts in one period (14 km) is reported, and saturated. */
    uint32_t c[3] = { 0, 0, 0 };
    assert_int_equal(ot_odom_update_u32(&o, c), OT_OK);
    c[0] = 1u << 30;
    assert_int_equal(ot_odom_update_u32(&o, c), OT_ERR_OVERFLOW);
    ot_pose_q_t p;
    ot_odom_pose_q20(&o, &p);
    assert_true(abs(p.x) < t_to_q20(2.0) && abs(p.y) < t_to_q20(2.0));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_32bit_wrap_is_invisible),
        cmocka_unit_test(test_16bit_wrap_and_largest_step),
        cmocka_unit_test(test_straight_line_and_rotation),
        cmocka_unit_test(test_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
