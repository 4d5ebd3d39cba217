/* test_ot_traj.c: trajectory set-up limits, the rose's start and end poses, circle periodicity
 * and path upload limits. (Derivatives over whole paths: test_fw_traj.py, against sympy.) */
#include "ot_test_util.h"
#include "ot_traj.h"

#define S_US 1000000LL

static void test_init_limits(void **state)
{
    (void)state;
    ot_traj_t tr;
    ot_path_t path;
    ot_path_clear(&path);
    assert_int_equal(ot_traj_init(NULL, OT_TRAJ_ROSE, 150 * S_US, 0, NULL), OT_ERR_ARG);
    assert_int_equal(ot_traj_init(&tr, (ot_traj_kind_t)7, 150 * S_US, 0, NULL), OT_ERR_ARG);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ROSE, S_US - 1, 0, NULL), OT_ERR_RANGE);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ROSE, S_US, 0, NULL), OT_OK);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ASTROID, (1LL << 31) - 1, 0, NULL), OT_OK);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ASTROID, 1LL << 31, 0, NULL), OT_ERR_RANGE);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_CIRCLE, 0, 0, NULL), OT_ERR_RANGE);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_PATH, 0, 0, NULL), OT_ERR_ARG);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_PATH, 0, 0, &path), OT_ERR_STATE);
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ROSE, 150 * S_US, 1LL << 61, NULL), OT_ERR_RANGE);
    /* A failed set-up leaves nothing to evaluate (and nothing to divide by zero). */
    ot_traj_point_t p;
    assert_int_equal(ot_traj_eval_q20(&tr, 0, &p), OT_ERR_STATE);
    static ot_traj_t zeroed;
    assert_int_equal(ot_traj_eval_q20(&zeroed, 0, &p), OT_ERR_STATE);
}

static void test_rose_ends(void **state)
{
    (void)state;
    ot_traj_t tr;
    ot_traj_point_t p;
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_ROSE, 150 * S_US, 3 * S_US, NULL), OT_OK);
    /* sigma = 0: x = 4 + 2 = 6, y = 0; heading along y' = 6 > 0, x' = 0: +pi/2. */
    assert_int_equal(ot_traj_eval_q20(&tr, 3 * S_US, &p), OT_OK);
    assert_true(fabs(t_q20(p.pose.x) - 6.0) < 2e-6 && fabs(t_q20(p.pose.y)) < 2e-6);
    assert_true(fabs(t_q28(p.pose.th) - T_PI / 2) < 2e-8);
    assert_int_equal(p.vel[0], 0);
    assert_int_equal(p.vel[1], 0);
    /* sigma_ddot = 8 pi / t0^2 at the start: y'' = y' sigma_ddot = 6 * 8 pi / 150^2. */
    assert_true(fabs(t_q20(p.acc[1]) - 6.0 * 8.0 * T_PI / 22500.0) < 1e-5);
    /* Long before and long after: at rest at the same point of the closed curve. */
    ot_traj_point_t q;
    assert_int_equal(ot_traj_eval_q20(&tr, -1000 * S_US, &q), OT_OK);
    assert_true(abs(q.pose.x - p.pose.x) <= 1 && q.acc[1] == 0);
    assert_int_equal(ot_traj_eval_q20(&tr, 1000 * S_US, &q), OT_OK);
    assert_true(abs(q.pose.x - p.pose.x) <= 2 && q.vel[0] == 0 && q.acc[0] == 0);
    /* Half way, sigma = pi: x = 4 - 2 = 2, y = 0, full speed sigma_dot = 4 pi / t0. */
    assert_int_equal(ot_traj_eval_q20(&tr, 78 * S_US, &q), OT_OK);
    assert_true(fabs(t_q20(q.pose.x) - 2.0) < 2e-6);
    /* speed |X'| sigma_dot with |X'|^2 = 20 + 16 cos(pi) = 4. */
    const double speed = hypot(t_q20(q.vel[0]), t_q20(q.vel[1]));
    assert_true(fabs(speed - 2.0 * 4.0 * T_PI / 150.0) < 1e-5);
}

static void test_circle_repeats(void **state)
{
    (void)state;
    ot_traj_t tr;
    ot_traj_point_t a;
    ot_traj_point_t b;
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_CIRCLE, 40 * S_US, 0, NULL), OT_OK);
    assert_int_equal(ot_traj_eval_q20(&tr, 7 * S_US + 123, &a), OT_OK);
    assert_int_equal(ot_traj_eval_q20(&tr, 1207 * S_US + 123, &b), OT_OK); /* 30 periods later */
    assert_true(abs(a.pose.x - b.pose.x) <= 1 && abs(a.pose.y - b.pose.y) <= 1);
    assert_true(abs(a.vel[0] - b.vel[0]) <= 1 && abs(a.acc[1] - b.acc[1]) <= 1);
    /* Quarter period: phase 0, the point (1, 1), moving in +y at 0.05 pi m/s. */
    assert_int_equal(ot_traj_eval_q20(&tr, 10 * S_US, &a), OT_OK);
    assert_true(fabs(t_q20(a.pose.x) - 1.0) < 2e-6 && fabs(t_q20(a.pose.y) - 1.0) < 2e-6);
    assert_true(fabs(t_q20(a.vel[1]) - 0.05 * T_PI) < 2e-6);
}

static void test_path_upload_limits(void **state)
{
    (void)state;
    static ot_path_t path;
    ot_path_segment_t seg = { 0 };
    ot_path_clear(&path);
    seg.duration_us = OT_PATH_MIN_DURATION_US - 1u;
    assert_int_equal(ot_path_append(&path, &seg), OT_ERR_RANGE);
    seg.duration_us = 0x80000000u;
    assert_int_equal(ot_path_append(&path, &seg), OT_ERR_RANGE);
    seg.duration_us = OT_PATH_MIN_DURATION_US;
    /* A line x = u from 0 to 1 m over each segment, offset per segment. */
    for (unsigned k = 0; k < OT_PATH_MAX_SEGMENTS; k++) {
        seg.coeff[0][0] = t_to_q20((double)k);
        seg.coeff[0][1] = t_to_q20(1.0);
        assert_int_equal(ot_path_append(&path, &seg), OT_OK);
    }
    assert_int_equal(ot_path_append(&path, &seg), OT_ERR_RANGE); /* full */
    ot_traj_t tr;
    ot_traj_point_t p;
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_PATH, 0, 0, &path), OT_OK);
    /* Middle of segment 5: x = 5.5, speed 1 m / 50 ms = 20 m/s. */
    assert_int_equal(ot_traj_eval_q20(&tr, 5 * 50000 + 25000, &p), OT_OK);
    assert_true(fabs(t_q20(p.pose.x) - 5.5) < 2e-6);
    assert_true(fabs(t_q20(p.vel[0]) - 20.0) < 1e-5);
    /* Going back in time finds the earlier segment again. */
    assert_int_equal(ot_traj_eval_q20(&tr, 1 * 50000 + 10000, &p), OT_OK);
    assert_true(fabs(t_q20(p.pose.x) - 1.2) < 2e-6);
    /* After the end: rest at the last point. */
    assert_int_equal(ot_traj_eval_q20(&tr, 1000 * S_US, &p), OT_OK);
    assert_true(fabs(t_q20(p.pose.x) - (double)OT_PATH_MAX_SEGMENTS) < 2e-6);
    assert_int_equal(p.vel[0], 0);
}

static void test_path_overflow_is_reported(void **state)
{
    (void)state;
    static ot_path_t path;
    ot_path_segment_t seg = { 0 };
    ot_path_clear(&path);
    seg.duration_us = OT_PATH_MIN_DURATION_US;
    seg.coeff[1][5] = INT32_MAX; /* y'' = 20 * 2048 / 0.05^2: beyond Q11.20 */
    assert_int_equal(ot_path_append(&path, &seg), OT_OK);
    ot_traj_t tr;
    ot_traj_point_t p;
    assert_int_equal(ot_traj_init(&tr, OT_TRAJ_PATH, 0, 0, &path), OT_OK);
    assert_int_equal(ot_traj_eval_q20(&tr, 40000, &p), OT_ERR_OVERFLOW);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_limits),
        cmocka_unit_test(test_rose_ends),
        cmocka_unit_test(test_circle_repeats),
        cmocka_unit_test(test_path_upload_limits),
        cmocka_unit_test(test_path_overflow_is_reported),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
