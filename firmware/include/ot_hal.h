/* ot_hal.h: the hardware abstraction a port provides to run the firmware, and the records that
 * cross it. Formats: Q11.20 duty and poses, Q3.28 headings, raw counts; times in microseconds. */
#ifndef OT_HAL_H
#define OT_HAL_H

#include "ot_control.h"
#include "ot_traj.h"
#include "ot_types.h"

/* Exactly one port is compiled in; its build defines the macro. */
#if defined(OT_PORT_POSIX)
#define OT_PORT_NAME "posix"        /* a process on the bench, over LCM (port/posix) */
#elif defined(OT_PORT_TEST)
#define OT_PORT_NAME "test"         /* a recording stand-in for the unit tests (test/firmware) */
#else
#error "unknown or missing port: define OT_PORT_POSIX, or add the new port's macro here"
#endif

/* One control period's measurement. */
typedef struct {
    int32_t seq;              /* control step k, from 0 */
    int64_t utime_us;         /* time of the sample */
    uint32_t encoder[3];      /* free-running counters (any width up to 32 bits, wrapping) */
} ot_hal_sensors_t;

/* A run's configuration (run_control_t), converted to the core's formats by the port. */
typedef struct {
    uint8_t robust;           /* 1: U_H on; 0: the baseline */
    uint8_t trajectory;       /* ot_traj_kind_t */
    int64_t t0_us;            /* Eq. 28/30 duration (the circle keeps Eq. 31's period) */
    int64_t start_us;         /* trajectory start time */
    q11_20_t u_limit;         /* |u_i| limit, 1.0 = supply */
    ot_pose_q_t x0;           /* initial pose of the odometry */
} ot_hal_run_t;

/* The command for the three H-bridges, with the step it answers. */
typedef struct {
    int32_t seq;
    int64_t utime_us;
    q11_20_t duty[3];
    uint32_t compare[3];
    int8_t direction[3];
    uint32_t status;
} ot_hal_bridges_t;

/* What the controller saw and computed in one step. */
typedef struct {
    int32_t seq;
    int64_t utime_us;
    ot_traj_point_t d;        /* X_d, Xdot_d, Xddot_d */
    ot_pose_q_t x;            /* odometry estimate */
    q11_20_t v[3];
    q11_20_t e[3];
    q11_20_t u[3];
    q11_20_t u_h[3];
    q11_20_t duty[3];
    uint32_t status;
} ot_hal_telemetry_t;

typedef enum {
    OT_HAL_EV_NONE = 0,       /* nothing arrived before the port's wait ended */
    OT_HAL_EV_SENSORS,        /* ev.sensors holds a new sample */
    OT_HAL_EV_RUN,            /* ev.run holds a new configuration (repeats are filtered by the port) */
    OT_HAL_EV_PATH,           /* ev.path holds an uploaded waypoint path */
    OT_HAL_EV_STOP            /* the run is over: disarm and return */
} ot_hal_event_kind_t;

typedef struct {
    ot_hal_event_kind_t kind;
    union {
        ot_hal_sensors_t sensors;
        ot_hal_run_t run;
        struct {
            const ot_path_segment_t *seg;   /* valid until the next ot_hal_wait_event */
            uint16_t n;
        } path;
    } u;
} ot_hal_event_t;

/* --- the functions every port implements --------------------------------------------- */
ot_err_t ot_hal_init(void);                                /* bring up timers, encoders, bridges and the link; bridges off */
ot_err_t ot_hal_wait_event(ot_hal_event_t *ev);            /* block until the next sample or command (OT_HAL_EV_NONE on timeout) */
void ot_hal_bridges_write(const ot_hal_bridges_t *cmd);    /* drive the three H-bridges, answering cmd->seq */
void ot_hal_bridges_off(void);                             /* all bridges off at once (errors, stop) */
void ot_hal_telemetry_send(const ot_hal_telemetry_t *t);   /* report one step; may drop it, must not block long */
void ot_hal_deinit(void);                                  /* release the link before returning from the application */

#endif /* OT_HAL_H */
