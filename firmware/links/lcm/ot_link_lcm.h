/* ot_link_lcm.h: what the LCM link needs before ot_link_init: the LCM URL and channel prefix.
 * No fixed-point formats of its own; it carries the records of ot_msg.h. */
#ifndef OT_LINK_LCM_H
#define OT_LINK_LCM_H

#include <stdint.h>

#include "ot_msg.h"

/* Stores the LCM URL (e.g. udpm://239.255.76.67:7667?ttl=0) and the channel prefix; both
 * strings must outlive the run. */
void ot_link_lcm_configure(const char *lcm_url, const char *prefix);

/* Nonzero if any publish failed during the run. */
int ot_link_lcm_failed(void);

/* Messages refused before decoding (a size or a length field that does not add up). */
uint32_t ot_link_lcm_refused(void);

/* The session stamped on every message sent; unset, that of the last run_control_t. */
void ot_link_lcm_set_session(uint64_t session);

/* Hands one raw message to the handler of <prefix>`suffix` (SENSORS, RUN or PATH) as
 * lcm_handle would, without a bus: for the fuzzer. ot_link_lcm_take then gives, without
 * blocking, each record it produced; 0 when there is none. */
void ot_link_lcm_inject(const char *suffix, const void *data, uint32_t size);
int ot_link_lcm_take(ot_msg_t *msg);

#endif /* OT_LINK_LCM_H */
