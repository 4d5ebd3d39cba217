/* ot_app.c: the firmware's main loop, shared by every port. */
#include "ot_app.h"
#include "ot_verify.h"

ot_err_t ot_app_init(ot_app_t *app)
{
    OT_VERIFY_PTR(app);
    OT_VERIFY_OK(ot_odom_init(&app->odom, &ot_gains_compiled, OT_APP_VEL_WINDOW));
    OT_VERIFY_OK(ot_control_init_q20(&app->ctl, &ot_gains_compiled));
    ot_path_clear(&app->path);
    app->configured = 0;
    app->have_last = 0;
    app->last_seq = 0;
    app->config_error = 0;
    return OT_OK;
}

static void configure_traj(ot_app_t *app)
{
    const ot_hal_run_t *run = &app->run;
    /* Eq. (31) fixes the circle's rate; t0 only sets the rose's and astroid's duration. */
    const int64_t t0 = (run->trajectory == (uint8_t)OT_TRAJ_CIRCLE) ? OT_APP_CIRCLE_PERIOD_US : run->t0_us;
    app->config_error &= ~OT_STATUS_ERR_TRAJ;
    if (ot_traj_init(&app->traj, (ot_traj_kind_t)run->trajectory, t0, run->start_us, &app->path) != OT_OK) {
        app->config_error |= OT_STATUS_ERR_TRAJ;
    }
}

static void configure(ot_app_t *app, const ot_hal_run_t *run)
{
    app->run = *run;
    app->config_error = 0;
    ot_odom_reset(&app->odom, &run->x0);
    ot_control_reset_q20(&app->ctl);
    ot_control_set_robust_q20(&app->ctl, run->robust);
    if (ot_control_set_limit_q20(&app->ctl, run->u_limit) != OT_OK) {
        app->config_error |= OT_STATUS_ERR_ARG;
    }
    configure_traj(app);
    app->configured = 1;
    app->have_last = 0;
}

static void load_path(ot_app_t *app, const ot_path_segment_t *seg, uint16_t n)
{
    ot_path_clear(&app->path);
    for (uint16_t k = 0; k < n; k++) {
        if (ot_path_append(&app->path, &seg[k]) != OT_OK) {
            ot_path_clear(&app->path);     /* all or nothing: a partial path is not the path */
            break;
        }
    }
    if (app->configured && (app->run.trajectory == (uint8_t)OT_TRAJ_PATH)) {
        configure_traj(app);
        app->have_last = 0;        /* a repeated sample is computed afresh with the new path */
    }
}

static void step(ot_app_t *app, const ot_hal_sensors_t *s)
{
    if (app->have_last && (s->seq == app->last_seq)) {
        /* The plant asked again (a reply was lost): answer identically, compute nothing. */
        ot_hal_bridges_write(&app->last_cmd);
        ot_hal_telemetry_send(&app->last_tel);
        return;
    }
    if (app->have_last && (s->seq < app->last_seq)) {
        return;   /* stale */
    }
    uint32_t flags = app->config_error;
    const uint32_t seq_gap = (app->have_last && (s->seq != app->last_seq + 1)) ? OT_STATUS_ERR_SEQ : 0u;

    ot_control_in_q20_t in;
    ot_control_out_q20_t out;
    if (ot_odom_update_u32(&app->odom, s->encoder) != OT_OK) {
        flags |= OT_STATUS_ERR_ODOMETRY;
    }
    ot_odom_pose_q20(&app->odom, &in.x);
    ot_odom_velocity_q20(&app->odom, in.v);
    if (ot_traj_eval_q20(&app->traj, s->utime_us, &in.d) != OT_OK) {
        flags |= OT_STATUS_ERR_TRAJ;
        in.d.pose = in.x;      /* hold still in telemetry; the bridges are off anyway */
        for (unsigned i = 0; i < 3u; i++) { in.d.vel[i] = 0; in.d.acc[i] = 0; }
    }
    (void)ot_control_step_q20(&app->ctl, &in, &out);
    if (flags != 0u) {
        ot_control_disarm_q20(&out, flags);
    }
    /* A skipped sample is reported but does not disarm: the counters are absolute. */
    out.status |= seq_gap;

    ot_hal_bridges_t *cmd = &app->last_cmd;
    ot_hal_telemetry_t *tel = &app->last_tel;
    cmd->seq = s->seq;
    cmd->utime_us = s->utime_us;
    tel->seq = s->seq;
    tel->utime_us = s->utime_us;
    tel->d = in.d;
    tel->x = in.x;
    for (unsigned i = 0; i < 3u; i++) {
        cmd->duty[i] = out.duty[i];
        cmd->compare[i] = out.compare[i];
        cmd->direction[i] = out.direction[i];
        tel->v[i] = in.v[i];
        tel->e[i] = out.e[i];
        tel->u[i] = out.u[i];
        tel->u_h[i] = out.u_h[i];
        tel->duty[i] = out.duty[i];
    }
    cmd->status = out.status;
    tel->status = out.status;
    app->last_seq = s->seq;
    app->have_last = 1;
    ot_hal_bridges_write(cmd);
    ot_hal_telemetry_send(tel);
}

int ot_app_handle(ot_app_t *app, const ot_hal_event_t *ev)
{
    switch (ev->kind) {
    case OT_HAL_EV_SENSORS:
        if (app->configured) {
            step(app, &ev->u.sensors);
        }
        return 0;
    case OT_HAL_EV_RUN:
        configure(app, &ev->u.run);
        return 0;
    case OT_HAL_EV_PATH:
        load_path(app, ev->u.path.seg, ev->u.path.n);
        return 0;
    case OT_HAL_EV_STOP:
        ot_hal_bridges_off();
        return 1;
    case OT_HAL_EV_NONE:
    default:
        return 0;
    }
}

int ot_app_run(ot_app_t *app)
{
    if ((ot_hal_init() != OT_OK) || (ot_app_init(app) != OT_OK)) {
        ot_hal_bridges_off();
        return 1;
    }
    int stop = 0;
    while (!stop) {
        ot_hal_event_t ev;
        if (ot_hal_wait_event(&ev) != OT_OK) {
            ot_hal_bridges_off();
            ot_hal_deinit();
            return 1;
        }
        stop = ot_app_handle(app, &ev);
    }
    ot_hal_bridges_off();
    ot_hal_deinit();
    return 0;
}
