/* ot_test_port.h: a recording board and link for the unit tests: scripted messages in, every
 * bridge write, command and telemetry kept. Formats: those of ot_board.h and ot_msg.h. */
#ifndef OT_TEST_PORT_H
#define OT_TEST_PORT_H

#include "ot_board.h"
#include "ot_link.h"

#define TP_MAX_OUT 64

#define TP_MAX_MARKS 64

typedef struct {
    /* board */
    uint64_t now_us;
    int follow; /* 1: the clock follows the samples' and ticks' time (a lock-step board) */
    uint32_t encoder[3];
    uint32_t pwm_period;
    ot_bridges_t bridges[TP_MAX_OUT];
    int n_bridges, n_off, n_board_init;
    ot_board_tick_fn tick_fn;
    void *tick_ctx;
    uint32_t tick_period_us;
    int link_sensors; /* 1: ot_board_sensors() is OT_BOARD_SENSORS_LINK (a PIL image) */
    ot_board_mark_t marks[TP_MAX_MARKS];
    int n_marks;
    /* link */
    const ot_msg_t *script;
    int n_script, next;
    int end_is_none; /* past the script: OT_MSG_NONE (a timer board) or a test failure */
    int wrap;        /* a full record starts again at 0 (the fuzzers), else a test failure */
    ot_msg_bridges_t cmd[TP_MAX_OUT];
    ot_msg_telemetry_t tel[TP_MAX_OUT];
    int n_cmd, n_tel, n_link_init, n_link_deinit;
    uint64_t link_session; /* the last session the protocol passed down (ot_link_session) */
    int n_link_session;
    ot_msg_facts_t facts; /* the last facts the protocol reported (ot_link_send_facts) */
    int n_facts;
} tp_state_t;

extern tp_state_t tp;

/* Clears the record; PWM period 4096, script empty. */
void tp_reset(void);

#endif /* OT_TEST_PORT_H */
