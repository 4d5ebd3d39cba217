/* ot_board_posix.c: ot_board.h for a process on the bench. The plant owns the encoders and the
 * bridges and reaches them through the link, so this board has only a clock. */
#define _POSIX_C_SOURCE 200809L
#include <signal.h>
#include <stdio.h>
#include <sys/prctl.h>
#include <unistd.h>

#include "ot_board.h"
#include "ot_board_config.h"
#include "ot_board_posix.h"

/* Kept in the executable, whatever refers to it: the bench reads it from the file. */
__attribute__((used)) const char ot_board_facts[] = OT_BOARD_FACTS;

ot_err_t ot_board_init(void)
{
    return OT_OK;
}

const char *ot_board_name(void)
{
    return OT_BOARD_NAME;
}

/* The board's clock is the simulation's: it follows the time of the plant's samples and clock
 * ticks, so a timeout lasts the same simulated time at any pace of the bench, and a host that
 * stalls stalls the plant's time with it. */
static uint64_t g_time_us;

void ot_board_time_follow(int64_t utime_us)
{
    if ((utime_us > 0) && ((uint64_t)utime_us > g_time_us)) {
        g_time_us = (uint64_t)utime_us;
    }
}

uint64_t ot_board_time_us(void)
{
    return g_time_us;
}

void ot_board_encoders_read(uint32_t count[3])
{
    /* Lock-step: the counters arrive in each sample, not from a timer of this board. */
    count[0] = 0u;
    count[1] = 0u;
    count[2] = 0u;
}

void ot_board_bridges_write(const ot_bridges_t *b)
{
    (void)b; /* the link's bridge command is what the plant applies */
}

void ot_board_bridges_off(void)
{
    /* The plant holds the last command until the next one, and a run ends only after its last step. */
}

uint32_t ot_board_pwm_period(void)
{
    return OT_BOARD_PWM_PERIOD;
}

ot_err_t ot_board_tick_start(uint32_t period_us, ot_board_tick_fn fn, void *ctx)
{
    (void)period_us;
    (void)fn;
    (void)ctx;
    return OT_ERR_STATE; /* the link's samples pace the law */
}

void ot_board_tick_stop(void) {}

ot_board_sensors_t ot_board_sensors(void)
{
    return OT_BOARD_SENSORS_LINK; /* the plant's samples */
}

void ot_board_mark(ot_board_mark_t at)
{
    (void)at; /* the bench's figures come from callgrind (make bench-firmware) */
}

void ot_board_posix_die_with_parent(void)
{
    const pid_t parent = getppid();
    if ((prctl(PR_SET_PDEATHSIG, SIGTERM) != 0) || (getppid() != parent)) {
        _exit(1);
    }
}

void ot_board_posix_report_failure(int failed_part)
{
    static const char *const part[] = { "nothing", "the board", "the link",
                                        "the controller (its compiled gains fail their check)",
                                        "the link, while the run was on" };
    const unsigned k = ((failed_part >= 0) && (failed_part < 5)) ? (unsigned)failed_part : 0u;
    fprintf(stderr, "error: the firmware stopped: %s failed\n", part[k]);
}
