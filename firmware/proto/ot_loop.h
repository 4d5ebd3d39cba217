/* ot_loop.h: the two ways to drive the application: a lock-step link's event loop, and the
 * control tick of a board whose timer runs the law. Formats: those of ot_msg.h. */
#ifndef OT_LOOP_H
#define OT_LOOP_H

#include "ot_proto.h"

/* Most link messages handled per tick, so a flooded bus cannot starve the law. */
#define OT_LOOP_MSGS_PER_TICK 8u

/* The part that did not start, for the port to report (the loop itself has no I/O). */
typedef enum {
    OT_LOOP_FAILED_NONE = 0,
    OT_LOOP_FAILED_BOARD,
    OT_LOOP_FAILED_LINK,
    OT_LOOP_FAILED_APP,    /* the compiled gains fail their check */
    OT_LOOP_FAILED_RECEIVE /* the link failed while the run was on */
} ot_loop_failed_t;

typedef struct {
    /* Set by the port before the loop starts; the defaults apply when not given. */
    ot_safety_config_t safety; /* the supervisor's configuration (ot_app_safety_defaults) */
    uint8_t safety_given;
    uint64_t session; /* the run's identifier, when the port knows it in advance */
    uint8_t session_given;
    ot_app_t app;
    ot_proto_t proto;
    int32_t tick_seq;         /* steps run by the tick since the run's configuration */
    volatile uint8_t stopped; /* set by the tick on a stop; read by the main loop */
    ot_loop_failed_t failed;  /* why ot_loop_lockstep returned 1, or ot_loop_timer_init failed */
} ot_loop_t;

/* Lock-step: init board, link and application, then answer each sample as it arrives until a
 * stop, polling the link watchdog at least once per control period of board time. The bridges
 * are off on return. Returns 0 after a stop, 1 if anything failed. */
int ot_loop_lockstep(ot_loop_t *l);

/* Timer-driven: init board, link and application; the caller then starts the board's tick with
 * ot_loop_tick. Returns OT_OK, or an error with the bridges off. */
ot_err_t ot_loop_timer_init(ot_loop_t *l);

/* One control tick: handles what the link has received (at most OT_LOOP_MSGS_PER_TICK
 * messages), polls the heartbeat watchdog, then runs ot_app_step on the board's encoders and
 * time and sends the telemetry. On a board whose readings are the link's samples
 * (ot_board_sensors), each sample among those messages runs the step instead, as in lock-step.
 * Calling context: the board's tick interrupt (ot_board_tick_fn), with ctx = the ot_loop_t. */
void ot_loop_tick(void *ctx);

#endif /* OT_LOOP_H */
