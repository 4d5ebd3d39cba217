/* ot_test_port.c: the recording board and link of ot_test_port.h. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <string.h>
#include <cmocka.h>

#include "ot_test_port.h"

tp_state_t tp;

void tp_reset(void)
{
    memset(&tp, 0, sizeof tp);
    tp.pwm_period = 4096u;
}

ot_err_t ot_board_init(void)
{
    tp.n_board_init++;
    return OT_OK;
}
const char *ot_board_name(void)
{
    return "test";
}
void ot_board_time_follow(int64_t utime_us)
{
    if (tp.follow && (utime_us > 0) && ((uint64_t)utime_us > tp.now_us)) {
        tp.now_us = (uint64_t)utime_us; /* as the posix board: the samples' time */
    }
}
uint64_t ot_board_time_us(void)
{
    return tp.now_us;
}
void ot_board_encoders_read(uint32_t count[3])
{
    memcpy(count, tp.encoder, sizeof tp.encoder);
}
void ot_board_bridges_write(const ot_bridges_t *b)
{
    if (tp.wrap && (tp.n_bridges >= TP_MAX_OUT)) {
        tp.n_bridges = 0;
    }
    assert_true(tp.n_bridges < TP_MAX_OUT);
    tp.bridges[tp.n_bridges++] = *b;
}
void ot_board_bridges_off(void)
{
    tp.n_off++;
}
uint32_t ot_board_pwm_period(void)
{
    return tp.pwm_period;
}
ot_err_t ot_board_tick_start(uint32_t period_us, ot_board_tick_fn fn, void *ctx)
{
    tp.tick_period_us = period_us;
    tp.tick_fn = fn;
    tp.tick_ctx = ctx;
    return OT_OK;
}
void ot_board_tick_stop(void)
{
    tp.tick_fn = NULL;
}
ot_board_sensors_t ot_board_sensors(void)
{
    return tp.link_sensors ? OT_BOARD_SENSORS_LINK : OT_BOARD_SENSORS_COUNTERS;
}
void ot_board_mark(ot_board_mark_t at)
{
    assert_true(at < OT_BOARD_MARKS);
    if (tp.n_marks < TP_MAX_MARKS) {
        tp.marks[tp.n_marks++] = at;
    }
}

ot_err_t ot_link_init(void)
{
    tp.n_link_init++;
    return OT_OK;
}
const char *ot_link_name(void)
{
    return "test";
}
void ot_link_deinit(void)
{
    tp.n_link_deinit++;
}
ot_err_t ot_link_receive(ot_msg_t *msg, uint32_t wait_us)
{
    if (tp.next >= tp.n_script) {
        assert_true(tp.end_is_none); /* a lock-step loop must stop at the scripted stop */
        msg->kind = OT_MSG_NONE;
        return OT_OK;
    }
    *msg = tp.script[tp.next++];
    if (msg->kind == OT_MSG_NONE) {
        tp.now_us += wait_us; /* a scripted silence lasts the whole wait, in board time */
    }
    return OT_OK;
}
void ot_link_send_bridges(const ot_msg_bridges_t *cmd)
{
    if (tp.wrap && (tp.n_cmd >= TP_MAX_OUT)) {
        tp.n_cmd = 0;
    }
    assert_true(tp.n_cmd < TP_MAX_OUT);
    tp.cmd[tp.n_cmd++] = *cmd;
}
void ot_link_send_telemetry(const ot_msg_telemetry_t *t)
{
    if (tp.wrap && (tp.n_tel >= TP_MAX_OUT)) {
        tp.n_tel = 0;
    }
    assert_true(tp.n_tel < TP_MAX_OUT);
    tp.tel[tp.n_tel++] = *t;
}
void ot_link_send_facts(const ot_msg_facts_t *f)
{
    tp.facts = *f;
    tp.n_facts++;
}
void ot_link_session(uint64_t session)
{
    tp.link_session = session;
    tp.n_link_session++;
}
