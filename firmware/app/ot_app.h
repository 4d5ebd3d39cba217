/* ot_app.h: the target-independent firmware loop: per sample, odometry -> trajectory -> control
 * law -> bridges and telemetry, through ot_hal.h. Formats: those of the core (Q11.20, Q3.28). */
#ifndef OT_APP_H
#define OT_APP_H

#include "ot_control.h"
#include "ot_hal.h"
#include "ot_odometry.h"
#include "ot_traj.h"

/* Velocity over one control period: in closed loop on the bench, the lag of a longer window
 * costs more tracking accuracy than its smaller count quantisation gains. */
#define OT_APP_VEL_WINDOW 1u
#define OT_APP_CIRCLE_PERIOD_US 40000000LL   /* Eq. (31): 0.05 pi rad/s */

/* The whole firmware state; static storage, no heap. */
typedef struct {
    ot_odom_t odom;
    ot_traj_t traj;
    ot_control_q20_t ctl;
    ot_path_t path;
    ot_hal_bridges_t last_cmd;
    ot_hal_telemetry_t last_tel;
    ot_hal_run_t run;         /* the current configuration */
    uint32_t config_error;    /* OT_STATUS_* bits that keep the bridges off for this run */
    int32_t last_seq;
    uint8_t configured;
    uint8_t have_last;
} ot_app_t;

/* Binds the compiled gains; nothing runs until a configuration arrives. */
ot_err_t ot_app_init(ot_app_t *app);

/* Handles one event. Returns 1 when the application should stop, else 0.
 * A repeated sample (same seq) is answered with the stored reply; an older one is ignored.
 * A path that arrives while a waypoint run is configured replaces that run's path (so a path
 * that trails its run_control_t still takes effect). */
int ot_app_handle(ot_app_t *app, const ot_hal_event_t *ev);

/* init, then wait and handle events until a stop; the bridges are off on return. */
int ot_app_run(ot_app_t *app);

#endif /* OT_APP_H */
