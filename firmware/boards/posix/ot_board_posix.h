/* ot_board_posix.h: what the posix board adds for a bench process besides ot_board.h.
 * Formats: board time in microseconds, a whole-number clock scale. */
#ifndef OT_BOARD_POSIX_H
#define OT_BOARD_POSIX_H

#include <stdint.h>

#define OT_BOARD_POSIX_CLOCK_SCALE_MAX 1000u

/* The board's clock runs `scale` times faster than the host's (1..OT_BOARD_POSIX_CLOCK_SCALE_MAX):
 * on a bench paced at N times real time its timeouts then last what they last on the MCU,
 * counted in the simulated time. Returns 0 for a scale out of range. */
int ot_board_posix_set_clock_scale(uint32_t scale);

/* Host time, in microseconds, that board_us of board time lasts (at least 1 for a nonzero wait). */
uint64_t ot_board_posix_host_us(uint32_t board_us);

/* The process dies (SIGTERM) with the bench that started it, even one killed with SIGKILL;
 * if that parent is already gone, it exits at once. Call first in main. */
void ot_board_posix_die_with_parent(void);

/* One line on stderr naming the part of the firmware that failed, for an exit status of 1:
 * the link has said what went wrong where it could; this says where. */
void ot_board_posix_report_failure(int failed_part);

#endif /* OT_BOARD_POSIX_H */
