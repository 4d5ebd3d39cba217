/* bench_step.c: omnitrack-fw-bench runs N control steps of the core (odometry update, rose
 * trajectory, robust control law, PWM mapping) so callgrind can count the instructions of
 * bench_steps(), and N steps of the whole application (ot_app_step: the encoder check and the
 * safety supervisor besides) in bench_app_steps(), on a board that only records. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ot_control.h"
#include "ot_odometry.h"
#include "ot_app.h"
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

/* The board of this measurement: it drives nothing. */
static ot_bridges_t g_bridges;
ot_err_t ot_board_init(void)
{
    return OT_OK;
}
const char *ot_board_name(void)
{
    return "bench";
}
uint64_t ot_board_time_us(void)
{
    return 0u;
}
void ot_board_time_follow(int64_t utime_us)
{
    (void)utime_us;
}
void ot_board_encoders_read(uint32_t count[3])
{
    count[0] = count[1] = count[2] = 0u;
}
void ot_board_bridges_write(const ot_bridges_t *b)
{
    g_bridges = *b;
}
void ot_board_bridges_off(void) {}
uint32_t ot_board_pwm_period(void)
{
    return BENCH_PWM_PERIOD;
}
ot_err_t ot_board_tick_start(uint32_t period_us, ot_board_tick_fn fn, void *ctx)
{
    (void)period_us;
    (void)fn;
    (void)ctx;
    return OT_ERR_STATE;
}
void ot_board_tick_stop(void) {}
ot_board_sensors_t ot_board_sensors(void)
{
    return OT_BOARD_SENSORS_COUNTERS;
}
void ot_board_mark(ot_board_mark_t at)
{
    (void)at;
}

static ot_app_t g_app;

__attribute__((noinline)) int32_t bench_app_steps(ot_app_t *app, int n, uint32_t period_us);
__attribute__((noinline)) int32_t bench_app_steps(ot_app_t *app, int n, uint32_t period_us)
{
    int32_t sink = 0;
    for (int k = 0; k < n; k++) {
        const ot_app_out_t *o = ot_app_step(app, g_counts[k], (int64_t)k * period_us);
        sink += o->cmd.duty[0] + (int32_t)o->cmd.bridges.compare[1] + (int32_t)o->cmd.status;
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
    if ((argc > 2) && (strcmp(argv[2], "app") == 0)) {
        /* the whole application, alone in this process, so each part is counted once a step */
        if (ot_app_init(&g_app) != OT_OK) {
            fprintf(stderr, "error: the compiled gains fail their check\n");
            return 1;
        }
        const ot_app_config_t cfg = { .robust = 1u,
                                      .trajectory = OT_TRAJ_ROSE,
                                      .t0_us = 150000000,
                                      .start_us = 0,
                                      .u_limit = OT_Q20_ONE,
                                      .x0 = x0 };
        ot_app_configure(&g_app, &cfg);
        printf("%d\n", (int)bench_app_steps(&g_app, n, ot_gains_compiled.control_period_us));
        return 0;
    }
    printf("%d\n", (int)bench_steps(&odom, &tr, &ctl, n, ot_gains_compiled.control_period_us));
    return 0;
}
