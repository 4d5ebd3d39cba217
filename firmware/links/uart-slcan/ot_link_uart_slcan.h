/* ot_link_uart_slcan.h: what the serial SLCAN link needs before ot_link_init: the node id and
 * the slow telemetry's rate. The frames are those of hil/msg/omnitrack.dbc. */
#ifndef OT_LINK_UART_SLCAN_H
#define OT_LINK_UART_SLCAN_H

#include <stdint.h>

typedef struct {
    uint8_t node;             /* 0..63 */
    uint16_t telemetry_every; /* slow telemetry every N steps; 0: none */
    uint32_t session;         /* the run's session (low 32 bits) in every CRC; 0: none */
} ot_link_uart_slcan_options_t;

void ot_link_uart_slcan_configure(const ot_link_uart_slcan_options_t *opt);

#endif /* OT_LINK_UART_SLCAN_H */
