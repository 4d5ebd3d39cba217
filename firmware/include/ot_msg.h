/* ot_msg.h: the records a link exchanges with the protocol layer, one per message of a run.
 * Formats: integers as they travel: Q11.20 (m, m/s, u), Q3.28 (rad), microseconds, raw counts. */
#ifndef OT_MSG_H
#define OT_MSG_H

#include "ot_board.h"
#include "ot_plan.h"
#include "ot_run_fields.h"
#include "ot_traj.h"
#include "ot_types.h"

typedef enum {
    OT_MSG_NONE = 0,      /* nothing arrived before the link's wait ended */
    OT_MSG_CONFIG,        /* u.config: configure a run (repeats are filtered by the protocol) */
    OT_MSG_PATH_BEGIN,    /* u.path_begin: a path upload of n segments starts */
    OT_MSG_PATH_SEGMENT,  /* u.path_segment: segment `index` of the upload */
    OT_MSG_PATH_END,      /* u.path_end: the upload is complete; it becomes the path, all or nothing */
    OT_MSG_SAMPLE,        /* u.sample: one control period's measurement (lock-step links) */
    OT_MSG_STOP,          /* the run is over: bridges off, the loop returns */
    OT_MSG_HEARTBEAT,     /* the bench is alive (timer-driven boards: the link watchdog's contact) */
    OT_MSG_TICK,          /* u.tick: a lock-step board's clock reached utime_us; no readings */
    OT_MSG_SESSION,       /* u.session: the bench announces the run's session (the protocol decides) */
    OT_MSG_FAULT_TRIGGER, /* u.fault_trigger: provoke a fault (the link asks its board; most refuse) */
    OT_MSG_PLAN_BEGIN,    /* u.plan_begin: a timing plan of n knots starts */
    OT_MSG_PLAN_CHUNK,    /* u.plan_chunk: the rates of knots index..index+count-1, in order */
    OT_MSG_PLAN_END       /* u.plan_end: the upload is complete; it becomes the plan, all or nothing */
} ot_msg_kind_t;

/* A run's configuration, unvalidated: the protocol checks every field. */
typedef struct {
    uint32_t tag;       /* the link's digest of what else the message carried; part of "same configuration" */
    int32_t steps;      /* the run's length in steps, as announced */
    int32_t robust;     /* nonzero: U_H on; 0: the baseline */
    int32_t trajectory; /* OT_TRAJ_* */
    int64_t t0_us;      /* Eq. 28/30 duration (the circle keeps Eq. 31's period) */
    int64_t start_us;   /* trajectory start time */
    q11_20_t u_limit;   /* |u_i| limit, 1.0 = supply */
    ot_pose_q_t x0;     /* initial pose of the odometry; the heading need not be wrapped */
    ot_run_options_wire_t options; /* the run options of hil/msg/run.toml, as they travel */
} ot_msg_config_t;

typedef struct {
    int32_t n_segments; /* 1..OT_PATH_MAX_SEGMENTS */
} ot_msg_path_begin_t;

typedef struct {
    int32_t index;       /* 0..n_segments-1, in order */
    int64_t duration_us; /* OT_PATH_MIN_DURATION_US..2^31-1 */
    q11_20_t coeff[3][OT_PATH_COEFFS];
} ot_msg_path_segment_t;

typedef struct {
    uint8_t intact; /* 0: the link saw a chunk lost or a checksum fail: the upload is void */
} ot_msg_path_end_t;

typedef struct {
    int32_t seq;         /* control step k, from 0 */
    int64_t utime_us;    /* time of the sample */
    uint32_t encoder[3]; /* free-running counters (any width up to 32 bits, wrapping) */
} ot_msg_sample_t;

typedef struct {
    int64_t utime_us; /* the simulated time of the step the sample would have been */
} ot_msg_tick_t;

typedef struct {
    uint64_t session; /* the announced session; CAN carries its low 32 bits */
} ot_msg_session_t;

typedef struct {
    int32_t n_knots; /* 0 (no plan) or 2..OT_PLAN_MAX_KNOTS */
    int64_t knot_us; /* OT_PLAN_MIN_KNOT_US..OT_PLAN_MAX_KNOT_US */
} ot_msg_plan_begin_t;

#define OT_PLAN_CHUNK_RATES 8u
typedef struct {
    int32_t index;                     /* the first knot, in order */
    uint32_t count;                    /* 1..OT_PLAN_CHUNK_RATES */
    int32_t rate[OT_PLAN_CHUNK_RATES]; /* Q2.14, unchecked */
} ot_msg_plan_chunk_t;

typedef struct {
    uint8_t intact; /* 0: the link saw a part lost: the upload is void */
    uint32_t crc32; /* of the rates, ot_plan_crc32: the protocol checks it */
} ot_msg_plan_end_t;

typedef struct {
    uint32_t kind; /* the exception to provoke: OT_MCU_FAULT_* (3..6) */
} ot_msg_fault_trigger_t;

typedef struct {
    ot_msg_kind_t kind;
    uint64_t session; /* the run's identifier as the message carried it; a link without one fills
                         in the session it checked (CAN: the CRC covers it) */
    union {
        ot_msg_config_t config;
        ot_msg_path_begin_t path_begin;
        ot_msg_path_segment_t path_segment;
        ot_msg_path_end_t path_end;
        ot_msg_sample_t sample;
        ot_msg_tick_t tick;
        ot_msg_session_t session;
        ot_msg_fault_trigger_t fault_trigger;
        ot_msg_plan_begin_t plan_begin;
        ot_msg_plan_chunk_t plan_chunk;
        ot_msg_plan_end_t plan_end;
    } u;
} ot_msg_t;

/* The command for the three H-bridges, with the step it answers (OT_ACTUATORS_UNSOLICITED_SEQ:
 * none; the supervisor tripped between samples and this is the safe state). */
typedef struct {
    int32_t seq;
    int64_t utime_us;
    q11_20_t duty[3];     /* the control law's saturated duty */
    ot_bridges_t bridges; /* duty in the board's PWM counts */
    uint32_t status;      /* OT_STATUS_* */
} ot_msg_bridges_t;

/* What the controller saw and computed in one step. */
typedef struct {
    int32_t seq;
    int64_t utime_us;
    ot_traj_point_t d; /* X_d, Xdot_d, Xddot_d */
    ot_pose_q_t x;     /* odometry estimate */
    q11_20_t v[3];
    q11_20_t e[3];
    q11_20_t u[3];
    q11_20_t u_h[3];
    q11_20_t duty[3];
    uint32_t status;
    int64_t path_lag_us; /* how far the path's clock lags the wall clock (time scaling; else 0) */
} ot_msg_telemetry_t;

/* What the firmware was built for, reported when a run is configured (ot_facts.h). */
typedef struct {
    const char *board;          /* the board's name */
    uint32_t board_id;          /* FNV-1a of it, for a link that cannot carry the name */
    uint32_t pwm_period_counts; /* the compare value at 100 % duty */
    uint32_t control_period_us; /* the gains' control period */
    const char *robot_sha256;   /* the robot file of the gains, SHA-256 in hex */
    uint32_t robot_sha32;       /* its first eight digits as a number */
    uint32_t plan_knots;        /* the timing plan it holds: its knots (0: none), */
    uint32_t plan_crc32;        /* and their CRC-32 (ot_plan_crc32) */
    uint8_t plan_refused;       /* the last plan upload failed its checks */
} ot_msg_facts_t;

#endif /* OT_MSG_H */
