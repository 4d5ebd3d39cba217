/* ot_facts.h: what this firmware was built for, reported over the link when a run is configured.
 * Formats: integers (counts, microseconds); the board's name hashed with FNV-1a, 32 bits. */
#ifndef OT_FACTS_H
#define OT_FACTS_H

#include "ot_msg.h"

/* The board, its PWM period, the gains' control period and the robot file of the gains. */
void ot_facts_get(ot_msg_facts_t *f);

/* FNV-1a (32 bits) of a NUL-terminated name: the board's identity on a link too narrow for it. */
uint32_t ot_facts_board_id(const char *name);

/* The first eight hex digits of a SHA-256 in hex, as a number; 0 if they are not hex digits. */
uint32_t ot_facts_sha32(const char *hex);

#endif /* OT_FACTS_H */
