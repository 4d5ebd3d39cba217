/* ot_facts.c: the build's facts, from the board and the compiled gains. */
#include "ot_facts.h"

#include "ot_board.h"
#include "ot_gains.h"
#include <stddef.h>

uint32_t ot_facts_board_id(const char *name)
{
    uint32_t h = 2166136261u;
    for (const char *c = name; (c != NULL) && (*c != '\0'); c++) {
        h = (h ^ (uint32_t)(uint8_t)*c) * 16777619u;
    }
    return h;
}

static int hex_digit(char c)
{
    if ((c >= '0') && (c <= '9')) {
        return c - '0';
    }
    if ((c >= 'a') && (c <= 'f')) {
        return c - 'a' + 10;
    }
    return -1;
}

uint32_t ot_facts_sha32(const char *hex)
{
    uint32_t v = 0u;
    for (unsigned i = 0; i < 8u; i++) {
        const int d = (hex != NULL) ? hex_digit(hex[i]) : -1; /* a short string stops at its NUL */
        if (d < 0) {
            return 0u;
        }
        v = (v << 4) | (uint32_t)d;
    }
    return v;
}

void ot_facts_get(ot_msg_facts_t *f)
{
    f->board = ot_board_name();
    f->board_id = ot_facts_board_id(f->board);
    f->pwm_period_counts = ot_board_pwm_period();
    f->control_period_us = ot_gains_compiled.control_period_us;
    f->robot_sha256 = ot_gains_compiled.robot_sha256;
    f->robot_sha32 = ot_facts_sha32(f->robot_sha256);
    f->plan_knots = 0u; /* the protocol adds the run's plan */
    f->plan_crc32 = 0u;
    f->plan_refused = 0u;
}
