/* bench_step.c: omnitrack-fw-bench runs N control steps of the core (odometry update, rose
 * trajectory, robust control law, PWM mapping) so callgrind can count the instructions of bench_steps(). */
#include <stdio.h>
#include <stdlib.h>

#include "ot_control.h"
#include "ot_odometry.h"
#include "ot_pwm.h"
#include "ot_traj.h"

#define MAX_STEPS        200000
#define BENCH_PWM_PERIOD 4096u /* a 12-bit timer, as on the bench board */

static uint32_t g_counts[MAX_STEPS][3];

/* The measured loop: everything the firmware does per control period, minus the I/O. */
__attribute__((noinline)) int32_t bench_steps(ot_odom_t *odom, ot_traj_t *tr, const ot_control_q20_t *ctl,
                                              int n, uint32_t period_us);
__attribute__((noinline)) int32_t bench_steps(ot_odom_t *odom, ot_traj_t *tr, const ot_control_q20_t *ctl,
                                              int n, uint32_t period_us)
{
    int32_t sink = 0;
    for (int k = 0; k < n; k++) {
        ot_control_in_q20_t in;
        ot_control_out_q20_t out;
        (void)ot_odom_update_u32(odom, g_counts[k]);
        ot_odom_pose_q20(odom, &in.x);
        ot_odom_velocity_q20(odom, in.v);
        (void)ot_traj_eval_q20(tr, (int64_t)k * period_us, &in.d);
        (void)ot_control_step_q20(ctl, &in, &out);
        ot_bridges_t b;
        ot_pwm_map_q20(out.duty, BENCH_PWM_PERIOD, &b);
        sink += out.duty[0] + (int32_t)b.compare[1] + b.direction[2];
    }
    return sink;
}

int main(int argc, char **argv)
{
    const int n = (argc > 1) ? atoi(argv[1]) : 10000;
    if ((n < 1) || (n > MAX_STEPS)) {
        fprintf(stderr, "error: steps must lie in 1..%d\n", MAX_STEPS);
        return 2;
    }
    /* Wheels turning at different steady rates: about 0.1 m/s each. */
    for (int k = 0; k < n; k++) {
        g_counts[k][0] = (uint32_t)k * 7u;
        g_counts[k][1] = 0u - (uint32_t)k * 5u;
        g_counts[k][2] = (uint32_t)k * 3u;
    }
    ot_odom_t odom;
    ot_traj_t tr;
    ot_control_q20_t ctl;
    const ot_pose_q_t x0 = { 5 << 20, -(1 << 20), 0 };
    if ((ot_odom_init(&odom, &ot_gains_compiled, 4) != OT_OK)
        || (ot_traj_init(&tr, OT_TRAJ_ROSE, 150000000, 0, NULL) != OT_OK)
        || (ot_control_init_q20(&ctl, &ot_gains_compiled) != OT_OK)) {
        fprintf(stderr, "error: set-up failed\n");
        return 1;
    }
    ot_odom_reset(&odom, &x0);
    printf("%d\n", (int)bench_steps(&odom, &tr, &ctl, n, ot_gains_compiled.control_period_us));
    return 0;
}
