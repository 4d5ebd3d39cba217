/* ot_link_can.h: what the CAN link needs before ot_link_init: the transport (an SLCAN device on
 * a TCP port of 127.0.0.1, or a SocketCAN interface), the node id and the telemetry rate. */
#ifndef OT_LINK_CAN_H
#define OT_LINK_CAN_H

#include <stdint.h>

typedef struct {
    uint16_t slcan_port;      /* nonzero: serve SLCAN on 127.0.0.1:port; 0 with no interface: any free port */
    const char *socketcan;    /* non-NULL: a SocketCAN interface (can0, vcan0) instead */
    uint8_t node;             /* 0..63 */
    uint16_t telemetry_every; /* slow telemetry every N steps; 0: none */
    int announce_fd;          /* where "listening 127.0.0.1:PORT" is written once bound; -1: nowhere */
    uint32_t session;         /* the run's session (low 32 bits) in every CRC; 0: none */
} ot_link_can_options_t;

void ot_link_can_configure(const ot_link_can_options_t *opt);

/* What the run saw, for the exit summary: frames in and out, refusals by reason, drops. */
void ot_link_can_report(void);

#endif /* OT_LINK_CAN_H */
