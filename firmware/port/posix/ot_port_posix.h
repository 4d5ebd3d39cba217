/* ot_port_posix.h: what the posix port needs before ot_hal_init: the LCM URL and channel prefix.
 * No fixed-point formats of its own; the HAL records are those of ot_hal.h. */
#ifndef OT_PORT_POSIX_H
#define OT_PORT_POSIX_H

#include "ot_verify.h"

/* Stores the LCM URL (e.g. udpm://239.255.76.67:7667?ttl=0) and the channel prefix; both
 * strings must outlive the run. */
void ot_port_posix_configure(const char *lcm_url, const char *prefix);

/* Nonzero if any publish failed during the run. */
int ot_port_posix_failed(void);

#endif /* OT_PORT_POSIX_H */
