/* ot_board_posix.h: what the posix board adds for a bench process besides ot_board.h.
 * No fixed-point formats of its own. */
#ifndef OT_BOARD_POSIX_H
#define OT_BOARD_POSIX_H

#include <stdint.h>

/* The process dies (SIGTERM) with the bench that started it, even one killed with SIGKILL;
 * if that parent is already gone, it exits at once. Call first in main. */
void ot_board_posix_die_with_parent(void);

/* One line on stderr naming the part of the firmware that failed, for an exit status of 1:
 * the link has said what went wrong where it could; this says where. */
void ot_board_posix_report_failure(int failed_part);

#endif /* OT_BOARD_POSIX_H */
