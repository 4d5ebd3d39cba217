/* ot_app.c: the application, shared by every board and link. */
#include "ot_app.h"

#include "ot_board.h"
#include "ot_pwm.h"
#include "ot_verify.h"

ot_err_t ot_app_init(ot_app_t *app)
{
    OT_VERIFY_PTR(app);
    OT_VERIFY_OK(ot_odom_init(&app->odom, &ot_gains_compiled, OT_APP_VEL_WINDOW));
    OT_VERIFY_OK(ot_control_init_q20(&app->ctl, &ot_gains_compiled));
    ot_path_clear(&app->path);
    ot_plan_clear(&app->plan);
    app->plan_refused = 0u;
    app->configured = 0;
    app->config_error = 0;
    /* counts = rim travel in one period / travel per count, rounded up.
     * Scaling: travel in um (< 2^32) shifted by the count's frac (<= 46) stays below 2^63. */
    const ot_gains_t *g = &ot_gains_compiled;
    const int64_t travel_um = ((int64_t)OT_APP_MAX_RIM_SPEED_UM_S * (int64_t)g->control_period_us) / 1000000;
    const int64_t per_count = (int64_t)*g->wheel_m_per_count * 1000000;
    OT_VERIFY(per_count > 0, OT_ERR_RANGE);
    const int64_t counts = ((travel_um << g->wheel_frac) + per_count - 1) / per_count;
    app->max_step_counts = (counts > (int64_t)INT32_MAX) ? (uint32_t)INT32_MAX : (uint32_t)counts;
    ot_safety_config_t cfg;
    ot_app_safety_defaults(app, &cfg);
    return ot_safety_init(&app->safety, &cfg);
}

void ot_app_safety_defaults(const ot_app_t *app, ot_safety_config_t *cfg)
{
    cfg->link_timeout_us = OT_APP_LINK_TIMEOUT_US;
    cfg->stall_time_us = OT_APP_STALL_TIME_US;
    /* Still: a count a period at most (13 mm/s of rim at 1 kHz with the paper's encoder); a
     * wheel the limit drives slowly, on a low u_limit, still turns faster than that. */
    cfg->stall_max_counts = (app->max_step_counts / 400u > 1u) ? app->max_step_counts / 400u : 1u;
    cfg->track_error_limit = OT_APP_TRACK_ERROR_LIMIT_Q20;
    cfg->safe_state = OT_SAFE_BRAKE;
}

ot_err_t ot_app_set_safety(ot_app_t *app, const ot_safety_config_t *cfg)
{
    OT_VERIFY_PTR(app);
    return ot_safety_init(&app->safety, cfg);
}
/* A counter step beyond what the wheel can turn in one period is a glitch or a forgery. */
static int encoders_plausible(const ot_app_t *app, const uint32_t encoder[3])
{
    if (!app->odom.primed) {
        return 1;
    }
    for (unsigned i = 0; i < 3u; i++) {
        const int32_t d = (int32_t)(encoder[i] - app->odom.last[i]);
        const uint32_t mag = (d < 0) ? (uint32_t)0 - (uint32_t)d : (uint32_t)d;
        if (mag > app->max_step_counts) {
            return 0;
        }
    }
    return 1;
}

static void select_traj(ot_app_t *app)
{
    const ot_app_config_t *cfg = &app->config;
    /* Eq. (31) fixes the circle's rate; t0 only sets the rose's and astroid's duration. */
    const int64_t t0 = (cfg->trajectory == OT_TRAJ_CIRCLE) ? (int64_t)OT_CIRCLE_PERIOD_US : cfg->t0_us;
    app->config_error &= ~OT_STATUS_ERR_TRAJ;
    if (ot_traj_init(&app->traj, cfg->trajectory, t0, cfg->start_us, &app->path) != OT_OK) {
        app->config_error |= OT_STATUS_ERR_TRAJ;
    }
}

/* The clock of a planned run starts at the plan's first rate (a plan from rest starts at the
 * slowest rate the clock takes). */
static void start_plan_clock(ot_app_t *app)
{
    if (app->plan.n > 0u) {
        ot_timescale_start(&app->timescale, ot_plan_rate_q30(&app->plan, 0));
    }
}

void ot_app_configure(ot_app_t *app, const ot_app_config_t *cfg)
{
    app->config = *cfg;
    app->config_error = cfg->options_refused ? OT_STATUS_ERR_ARG : 0u;
    ot_safety_rearm(&app->safety); /* a new configuration is the explicit re-arm */
    ot_odom_reset(&app->odom, &cfg->x0);
    ot_control_reset_q20(&app->ctl);
    ot_control_set_robust_q20(&app->ctl, cfg->robust);
    if (ot_control_set_limit_q20(&app->ctl, cfg->u_limit) != OT_OK) {
        app->config_error |= OT_STATUS_ERR_ARG;
    }
    ot_timescale_params_t ts;
    ot_timescale_default_params(&ts);
    if ((ot_timescale_init(&app->timescale, &ts, cfg->u_limit, app->ctl.g->control_period_us) != OT_OK)
        && cfg->options.time_scaling) {
        app->config_error |= OT_STATUS_ERR_ARG;
    }
    start_plan_clock(app);
    select_traj(app);
    app->configured = 1;
}

void ot_app_set_plan(ot_app_t *app, const ot_plan_t *plan)
{
    if (ot_plan_check(plan) != OT_OK) {
        ot_app_refuse_plan(app);
        return;
    }
    app->plan = *plan;
    app->plan_refused = 0u;
    if (app->configured) {
        ot_timescale_reset(&app->timescale);
        start_plan_clock(app);
    }
}

void ot_app_refuse_plan(ot_app_t *app)
{
    ot_plan_clear(&app->plan);
    app->plan_refused = 1u;
}

void ot_app_set_path(ot_app_t *app, const ot_path_t *path)
{
    app->path = *path;
    if (app->configured && (app->config.trajectory == OT_TRAJ_PATH)) {
        select_traj(app);
    }
}

static void disarmed_result(ot_app_out_t *o, int64_t now_us, uint32_t status)
{
    o->cmd.utime_us = now_us;
    o->tel.utime_us = now_us;
    for (unsigned i = 0; i < 3u; i++) {
        o->cmd.duty[i] = 0;
        o->cmd.bridges.compare[i] = 0;
        o->cmd.bridges.direction[i] = 0;
        o->tel.duty[i] = 0;
    }
    o->tel.path_lag_us = 0;
    o->cmd.status = status | OT_STATUS_DISARMED;
    o->tel.status = o->cmd.status;
}

static void safe_command(ot_app_t *app, ot_app_out_t *o, ot_control_out_q20_t *out, uint32_t flags)
{
    ot_control_disarm_q20(out, flags);
    ot_safety_bridges(&app->safety, ot_board_pwm_period(), &o->cmd.bridges);
}

int ot_app_poll(ot_app_t *app, uint64_t now_us)
{
    if (!app->configured) {
        return 0;
    }
    ot_pose_q_t pose;
    ot_odom_pose_q20(&app->odom, &pose);
    if (!ot_safety_poll(&app->safety, now_us, &pose)) {
        return 0;
    }
    /* No sample to run the law on: brake or coast now; a timer board's next tick may hold. */
    ot_msg_bridges_t *cmd = &app->out.cmd;
    ot_safety_bridges(&app->safety, ot_board_pwm_period(), &cmd->bridges);
    for (unsigned i = 0; i < 3u; i++) {
        cmd->duty[i] = 0;
    }
    cmd->status = (cmd->status & ~OT_STATUS_ERR_MASK) | app->config_error | app->safety.tripped
                  | OT_STATUS_FAILSAFE | OT_STATUS_DISARMED;
    app->out.tel.status = cmd->status;
    ot_board_bridges_write(&cmd->bridges);
    return 1;
}

static void hold_point(const ot_safety_t *s, ot_traj_point_t *d)
{
    d->pose = s->hold;
    for (unsigned i = 0; i < 3u; i++) {
        d->vel[i] = 0;
        d->acc[i] = 0;
    }
}

const ot_app_out_t *ot_app_step(ot_app_t *app, const uint32_t encoder[3], int64_t now_us)
{
    ot_app_out_t *o = &app->out;
    if (!app->configured) {
        ot_board_bridges_off();
        disarmed_result(o, now_us, OT_STATUS_ERR_STATE);
        return o;
    }
    ot_board_mark(OT_BOARD_MARK_BEGIN);
    uint32_t flags = 0u;
    ot_control_in_q20_t in;
    ot_control_out_q20_t out;
    int32_t step[3] = { 0, 0, 0 };
    const int believed = encoders_plausible(app, encoder);
    if (app->odom.primed) {
        for (unsigned i = 0; i < 3u; i++) {
            step[i] = (int32_t)(encoder[i] - app->odom.last[i]); /* modular: any counter width */
        }
    }
    if (!believed) {
        /* Not believed: the pose is kept, and the supervisor trips. */
        ot_odom_pose_q20(&app->odom, &in.x);
        ot_safety_trip(&app->safety, OT_STATUS_ERR_ENCODER, (uint64_t)now_us, &in.x);
    } else if (ot_odom_update_u32(&app->odom, encoder) != OT_OK) {
        flags |= OT_STATUS_ERR_ODOMETRY;
    }
    flags |= app->config_error | (app->plan_refused ? OT_STATUS_ERR_ARG : 0u);
    ot_odom_pose_q20(&app->odom, &in.x);
    ot_odom_velocity_q20(&app->odom, in.v);
    ot_board_mark(OT_BOARD_MARK_ODOMETRY);
    const int reactive = (app->config.options.time_scaling != 0u);
    const int planned = (app->plan.n > 0u);
    const int scaled = reactive || planned;
    const int64_t path_us = scaled ? ot_timescale_clock(&app->timescale, now_us) : now_us;
    if (ot_traj_eval_q20(&app->traj, path_us, &in.d) != OT_OK) {
        flags |= OT_STATUS_ERR_TRAJ;
        in.d.pose = in.x; /* hold still in telemetry; the bridges are off anyway */
        for (unsigned i = 0; i < 3u; i++) {
            in.d.vel[i] = 0;
            in.d.acc[i] = 0;
        }
    } else if (scaled) {
        ot_timescale_scale(&app->timescale, &in.d);
    }
    ot_safety_t *s = &app->safety;
    if (ot_safety_holding(s)) {
        hold_point(s, &in.d);
    }
    ot_board_mark(OT_BOARD_MARK_TRAJECTORY);
    (void)ot_control_step_q20(&app->ctl, &in, &out);
    if ((flags == 0u) && (s->tripped == 0u)) {
        const uint32_t sat = out.status & (OT_STATUS_SAT_U1 | OT_STATUS_SAT_U2 | OT_STATUS_SAT_U3);
        const uint32_t fresh =
            ot_safety_check_step(s, sat, step, out.e, app->ctl.g->control_period_us, (uint64_t)now_us, &in.x);
        if ((fresh != 0u) && ot_safety_holding(s)) {
            hold_point(s, &in.d); /* the law is stateless: this step already steers to the hold */
            (void)ot_control_step_q20(&app->ctl, &in, &out);
        }
    }
    ot_board_mark(OT_BOARD_MARK_LAW);
    const int tripped = (s->tripped != 0u);
    const int holding = ot_safety_holding(s);
    if (scaled && (flags == 0u) && !tripped && ((out.status & OT_STATUS_DISARMED) == 0u)) {
        if (reactive) {
            ot_timescale_update(&app->timescale, out.u); /* u of the path: the next step's rate */
        }
        if (planned) {
            /* the plan's rate where the next step will be (a period on, at the most) caps it */
            const int64_t next_us = (path_us > INT64_MAX - (int64_t)app->ctl.g->control_period_us)
                                        ? INT64_MAX
                                        : path_us + (int64_t)app->ctl.g->control_period_us;
            ot_timescale_follow(&app->timescale, ot_plan_rate_q30(&app->plan, next_us), reactive);
        }
    }
    ot_msg_bridges_t *cmd = &o->cmd;
    ot_msg_telemetry_t *tel = &o->tel;
    if (tripped && !holding) {
        safe_command(app, o, &out, flags | s->tripped | OT_STATUS_FAILSAFE);
    } else if (flags != 0u) {
        ot_control_disarm_q20(&out, flags | (tripped ? (s->tripped | OT_STATUS_FAILSAFE) : 0u));
        ot_pwm_map_q20(out.duty, ot_board_pwm_period(), &cmd->bridges);
    } else {
        if (tripped) {
            out.status |= s->tripped | OT_STATUS_FAILSAFE;
        }
        ot_pwm_map_q20(out.duty, ot_board_pwm_period(), &cmd->bridges);
    }
    cmd->utime_us = now_us;
    tel->utime_us = now_us;
    tel->d = in.d;
    tel->x = in.x;
    for (unsigned i = 0; i < 3u; i++) {
        cmd->duty[i] = out.duty[i];
        tel->v[i] = in.v[i];
        tel->e[i] = out.e[i];
        tel->u[i] = out.u[i];
        tel->u_h[i] = out.u_h[i];
        tel->duty[i] = out.duty[i];
    }
    cmd->status = out.status;
    tel->status = out.status;
    tel->path_lag_us = scaled ? ot_timescale_lag_us(&app->timescale) : 0;
    if (tripped && !holding) {
        ot_board_bridges_write(&cmd->bridges); /* the safe state: brake or coast */
    } else if ((out.status & OT_STATUS_DISARMED) != 0u) {
        ot_board_bridges_off();
    } else {
        ot_board_bridges_write(&cmd->bridges);
    }
    ot_board_mark(OT_BOARD_MARK_END);
    return o;
}

int ot_app_configured(const ot_app_t *app)
{
    return app->configured ? 1 : 0;
}

int ot_app_runs_path(const ot_app_t *app)
{
    return (app->configured && (app->config.trajectory == OT_TRAJ_PATH)) ? 1 : 0;
}

uint32_t ot_app_control_period_us(const ot_app_t *app)
{
    return app->ctl.g->control_period_us;
}

const ot_msg_bridges_t *ot_app_command(const ot_app_t *app)
{
    return &app->out.cmd;
}

uint64_t ot_app_last_contact_us(const ot_app_t *app)
{
    return app->safety.last_contact_us;
}

void ot_app_contact(ot_app_t *app, uint64_t now_us)
{
    ot_safety_contact(&app->safety, now_us);
}

void ot_app_trip(ot_app_t *app, uint32_t cause, uint64_t now_us)
{
    ot_pose_q_t pose;
    ot_odom_pose_q20(&app->odom, &pose);
    ot_safety_trip(&app->safety, cause, now_us, &pose);
}

void ot_app_expect_silence(ot_app_t *app)
{
    app->safety.watching = 0u;
}
