/* ot_link_stm32_can.h: what the STM32F405 image's link needs before ot_link_init: the node id, the
 * slow telemetry's rate, a session known in advance. The frames are those of hil/msg/omnitrack.dbc,
 * on bxCAN1 and on USART2 in SLCAN framing. No fixed-point formats. */
#ifndef OT_LINK_STM32_CAN_H
#define OT_LINK_STM32_CAN_H

#include <stdint.h>

typedef struct {
    uint8_t node;             /* 0..63 */
    uint16_t telemetry_every; /* slow telemetry every N steps; 0: none */
    uint32_t session; /* the run's session (low 32 bits) in every CRC until a SESSION frame; 0: none */
} ot_link_stm32_can_options_t;

void ot_link_stm32_can_configure(const ot_link_stm32_can_options_t *opt);

#endif /* OT_LINK_STM32_CAN_H */
