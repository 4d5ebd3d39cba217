/* ot_safety.h: the safety supervisor: link watchdog, stall and tracking checks, and the safe
 * state it holds the bridges in once a fault trips, latched until an explicit re-arm.
 * Formats: times in the board's own microseconds, errors Q11.20 m, raw counter steps. */
#ifndef OT_SAFETY_H
#define OT_SAFETY_H

#include "ot_board.h"
#include "ot_protocol.h"
#include "ot_types.h"

/* What the supervisor watches, and what it does on a trip. A zero time or bound turns that
 * check off. */
typedef struct {
    uint32_t link_timeout_us;   /* no contact (sample, or heartbeat on a timer board) this long */
    uint32_t stall_time_us;     /* a wheel at the duty limit without turning this long */
    uint32_t stall_max_counts;  /* a counter step of at most this per period: the wheel is still */
    q11_20_t track_error_limit; /* |e_x| or |e_y| beyond this, once the path was reached */
    uint8_t safe_state;         /* OT_SAFE_COAST, OT_SAFE_BRAKE or OT_SAFE_HOLD */
} ot_safety_config_t;

typedef struct {
    ot_safety_config_t cfg;
    uint32_t tripped;         /* the OT_STATUS_FAULT_MASK causes seen since the re-arm; 0: none */
    uint8_t watching;         /* the watchdog runs: a contact came since the re-arm */
    uint8_t on_path;          /* the tracking check runs: the error was once within its bound */
    uint64_t last_contact_us; /* board time of the last contact */
    uint64_t trip_us;         /* board time of the first trip */
    uint32_t still_us[3];     /* time each wheel has been at the limit without turning */
    ot_pose_q_t hold;         /* the decelerate-and-hold target: the estimate at the trip */
} ot_safety_t;

/* The causes the law can still act on: the encoders are believed, so it can hold a pose. */
#define OT_SAFETY_HOLDABLE (OT_STATUS_FAULT_TRACKING | OT_STATUS_FAULT_LINK)

/* Checks and binds cfg; OT_ERR_ARG for an unknown safe state. Nothing is tripped. */
ot_err_t ot_safety_init(ot_safety_t *s, const ot_safety_config_t *cfg);

/* The explicit re-arm (a new configuration): clears the latch; the watchdog waits for a contact. */
void ot_safety_rearm(ot_safety_t *s);

/* A valid sample or heartbeat arrived at board time now_us. */
void ot_safety_contact(ot_safety_t *s, uint64_t now_us);

/* The watchdog: trips OT_STATUS_FAULT_LINK once now_us is link_timeout_us past the last
 * contact. Returns 1 only on the call that trips it. pose: the estimate to hold. */
int ot_safety_poll(ot_safety_t *s, uint64_t now_us, const ot_pose_q_t *pose);

/* Latches cause (OT_STATUS_FAULT_MASK bits); the first trip sets the hold pose and time. */
void ot_safety_trip(ot_safety_t *s, uint32_t cause, uint64_t now_us, const ot_pose_q_t *pose);

/* The per-step checks after the law ran: sat is the law's OT_STATUS_SAT_U* bits, step the
 * counter steps of this period, e the tracking error. Trips and returns any new causes. */
uint32_t ot_safety_check_step(ot_safety_t *s, uint32_t sat, const int32_t step[3], const q11_20_t e[3],
                              uint32_t period_us, uint64_t now_us, const ot_pose_q_t *pose);

/* 1 while tripped with the law steering to the hold pose (OT_SAFE_HOLD and holdable causes). */
int ot_safety_holding(const ot_safety_t *s);

/* The bridges of the safe state when not holding: all open (coast) or both low sides on (brake). */
void ot_safety_bridges(const ot_safety_t *s, uint32_t pwm_period, ot_bridges_t *b);

#endif /* OT_SAFETY_H */
