/* ot_app.h: the application: per control period, odometry -> trajectory -> control law -> bridges.
 * Formats: those of the core (Q11.20, Q3.28); encoders raw counts, times in microseconds. */
#ifndef OT_APP_H
#define OT_APP_H

#include "ot_control.h"
#include "ot_msg.h"
#include "ot_odometry.h"
#include "ot_safety.h"
#include "ot_timescale.h"
#include "ot_traj.h"

/* The fastest a wheel rim can move, µm/s: beyond it a counter step is a glitch, not motion.
 * Two and a half times the paper's top speed (1.96 m/s, Section 2). */
#define OT_APP_MAX_RIM_SPEED_UM_S 5000000

/* Velocity over one control period: in closed loop on the bench, the lag of a longer window
 * costs more tracking accuracy than its smaller count quantisation gains. */
#define OT_APP_VEL_WINDOW 1u

/* The supervisor's defaults (ot_app_init); a board or the run's options may set others.
 * 20 ms without a sample is 20 lost periods at 1 kHz: no lock-step bench stalls that long. */
#define OT_APP_LINK_TIMEOUT_US       20000u
/* A timer-driven board hears the bench's heartbeat instead, sent every 20 ms or so: 100 ms is
 * five lost in a row. */
#define OT_APP_HEARTBEAT_TIMEOUT_US  100000u
/* A wheel pushed at the limit for a quarter second without turning is blocked. */
#define OT_APP_STALL_TIME_US         250000u
/* The path is lost 0.5 m off it: half a door's width (hil/scenarios/doorway.toml). */
#define OT_APP_TRACK_ERROR_LIMIT_Q20 (OT_Q20_ONE / 2)

/* A validated run configuration in the core's formats. */
typedef struct {
    uint8_t robust; /* 1: U_H on; 0: the baseline */
    ot_traj_kind_t trajectory;
    int64_t t0_us;
    int64_t start_us;
    q11_20_t u_limit;
    ot_pose_q_t x0;           /* heading wrapped to [-pi, pi) */
    ot_run_options_t options; /* the run options of hil/msg/run.toml */
    uint8_t options_refused;  /* 1: an option was outside its range: the run is refused */
} ot_app_config_t;

/* What one step produced: the bridge command and the telemetry (seq left to the caller). */
typedef struct {
    ot_msg_bridges_t cmd;
    ot_msg_telemetry_t tel;
} ot_app_out_t;

/* The whole application state; static storage, no heap. */
typedef struct {
    ot_odom_t odom;
    ot_traj_t traj;
    ot_timescale_t timescale; /* the path's clock of a time-scaled run */
    ot_control_q20_t ctl;
    ot_path_t path;
    ot_plan_t plan;       /* the planned timing of the path (n = 0: none) */
    uint8_t plan_refused; /* the last plan upload failed its checks: the run is refused */
    ot_app_config_t config;
    uint32_t config_error;    /* OT_STATUS_* bits that keep the bridges off for this run */
    ot_safety_t safety;       /* faults latch here until the next configuration */
    uint32_t max_step_counts; /* the largest plausible counter step in one period */
    uint8_t configured;
    ot_app_out_t out; /* the last step's result */
} ot_app_t;

/* Binds the compiled gains and the supervisor's defaults; the bridges stay off until a
 * configuration arrives. */
ot_err_t ot_app_init(ot_app_t *app);

/* The supervisor's defaults for these gains: OT_APP_* above, a still wheel at 1/400 of the
 * plausible counter step (at least one count), the brake as the safe state. */
void ot_app_safety_defaults(const ot_app_t *app, ot_safety_config_t *cfg);

/* Replaces the supervisor's configuration (OT_ERR_ARG if it is invalid); it takes effect now. */
ot_err_t ot_app_set_safety(ot_app_t *app, const ot_safety_config_t *cfg);

/* The link watchdog at board time now_us. On the call that trips it the bridges go to the safe
 * state and it returns 1, with the safe command in app->out.cmd for the link to report. */
int ot_app_poll(ot_app_t *app, uint64_t now_us);

/* Starts a run: resets odometry and controller, selects the trajectory, and re-arms the
 * supervisor (the only way to clear a latched fault). A configuration the core refuses keeps
 * the bridges off for the run (OT_STATUS_ERR_ARG or _ERR_TRAJ). */
void ot_app_configure(ot_app_t *app, const ot_app_config_t *cfg);

/* Replaces the waypoint path (empty: no path); a configured path run re-selects its trajectory. */
void ot_app_set_path(ot_app_t *app, const ot_path_t *path);

/* Replaces the planned timing (n = 0: none): its rates cap the path clock's, which follows them
 * alone without time scaling; a configured run starts its clock at the plan's first rate. A plan
 * that fails ot_plan_check is none, and keeps the bridges off (OT_STATUS_ERR_ARG) until another. */
void ot_app_set_plan(ot_app_t *app, const ot_plan_t *plan);

/* A plan upload that failed (lost part, bad CRC): no plan, and the bridges off until another. */
void ot_app_refuse_plan(ot_app_t *app);

/* One control period from the encoder counts at now_us: writes the bridges through ot_board.h
 * and returns the step's result. With time scaling the path is evaluated on its own clock and its
 * feedforward scaled to the clock's rate, and a step on the path (armed, not holding) sets the
 * next step's rate from its u; without, the path's time is now_us and nothing else differs.
 * Unconfigured, the bridges are switched off and the result says OT_STATUS_ERR_STATE |
 * OT_STATUS_DISARMED. Tripped, the result says OT_STATUS_FAILSAFE
 * and its causes, and the bridges are in the safe state: the hold law, or else brake or coast.
 * Calling context: once per period, from the control tick or a lock-step link's sample. */
const ot_app_out_t *ot_app_step(ot_app_t *app, const uint32_t encoder[3], int64_t now_us);

/* What the protocol and the loop read and tell of the application, so that no layer above
 * reaches into its parts. */
int ot_app_configured(const ot_app_t *app); /* a configuration was taken */
int ot_app_runs_path(const ot_app_t *app);  /* configured for the uploaded waypoint path */
uint32_t ot_app_control_period_us(const ot_app_t *app);
const ot_msg_bridges_t *ot_app_command(const ot_app_t *app); /* the bridges as driven now */
uint64_t ot_app_last_contact_us(const ot_app_t *app);        /* the watchdog's last contact */
void ot_app_contact(ot_app_t *app, uint64_t now_us);         /* the link was heard at now_us */
/* The supervisor trips for `cause` (OT_STATUS_FAULT_*) at the odometry's pose. */
void ot_app_trip(ot_app_t *app, uint32_t cause, uint64_t now_us);
/* The run's last step is done: the silence until its stop does not trip the watchdog. */
void ot_app_expect_silence(ot_app_t *app);

#endif /* OT_APP_H */
