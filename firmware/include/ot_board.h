/* ot_board.h: what a piece of hardware provides to the firmware: time, encoders, bridges, tick.
 * Formats: time in microseconds (monotonic), raw encoder counts, PWM compare counts. */
#ifndef OT_BOARD_H
#define OT_BOARD_H

#include "ot_types.h"

/* One command for the three H-bridges, in the board's own PWM counts. Direction 0 is off: with
 * compare 0 every switch is open (coast); with compare > 0 both low sides conduct for compare
 * counts of each period (brake). */
typedef struct {
    uint32_t compare[3]; /* 0..ot_board_pwm_period() */
    int8_t direction[3]; /* +1 forward, -1 reverse, 0 off (coast or brake, as above) */
} ot_bridges_t;

typedef void (*ot_board_tick_fn)(void *ctx);

/* Where the law's encoder readings come from. A board with counters of its own runs the law on
 * them from its tick and refuses samples from a link: a bus must not speak for its encoders. A
 * board whose readings are the link's samples (the posix lock-step board, a processor-in-the-loop
 * image) runs the law once per sample, and its clock follows the samples' time. */
typedef enum { OT_BOARD_SENSORS_COUNTERS = 0, OT_BOARD_SENSORS_LINK = 1 } ot_board_sensors_t;

/* The points of a control step that a board with a cycle counter profiles (ot_app_step marks
 * each); a board without one ignores them. */
typedef enum {
    OT_BOARD_MARK_BEGIN = 0,  /* the step starts */
    OT_BOARD_MARK_ODOMETRY,   /* the pose and velocity estimates are updated */
    OT_BOARD_MARK_TRAJECTORY, /* the desired pose, velocity and acceleration are evaluated */
    OT_BOARD_MARK_LAW,        /* the control law and the supervisor's checks have run */
    OT_BOARD_MARK_END,        /* the bridges are written and the telemetry is complete */
    OT_BOARD_MARKS
} ot_board_mark_t;

/* Each board implements exactly this set; the build compiles in one board (firmware/boards/). */
ot_err_t ot_board_init(void);                   /* clocks, timers, encoders, bridges; the bridges start off */
const char *ot_board_name(void);                /* the board folder's name */
uint64_t ot_board_time_us(void);                /* monotonic time of the board's own clock */
void ot_board_time_follow(int64_t utime_us);    /* a lock-step board's clock is the samples' time (the
                                                plant's): it moves on to utime_us; a board with a
                                                timer of its own ignores it */
void ot_board_encoders_read(uint32_t count[3]); /* the three free-running counters (wrapping) */
void ot_board_bridges_write(const ot_bridges_t *b); /* compare value and direction of each bridge */
void ot_board_bridges_off(void);                    /* all bridges off at once; safe from any context */
uint32_t ot_board_pwm_period(void);                 /* the compare value at 100 % duty */
ot_err_t ot_board_tick_start(
    uint32_t period_us, ot_board_tick_fn fn,
    void *ctx); /* fn from the control tick; OT_ERR_STATE where a lock-step link paces the law */
void ot_board_tick_stop(void);             /* no tick after it returns */
ot_board_sensors_t ot_board_sensors(void); /* where the law's readings come from (above) */
void ot_board_mark(ot_board_mark_t at);    /* a profiling point of the step (above) */

#endif /* OT_BOARD_H */
