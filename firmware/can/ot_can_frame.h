/* ot_can_frame.h: one classic CAN 2.0 frame with an 11-bit identifier, and the identifier layout
 * node_id << 5 | command of hil/msg/omnitrack.dbc. Formats: raw bytes, identifiers 0..0x7FF. */
#ifndef OT_CAN_FRAME_H
#define OT_CAN_FRAME_H

#include <stdint.h>

#define OT_CAN_ID_MAX     0x7FFu
#define OT_CAN_NODE_SHIFT 5u
#define OT_CAN_CMD_MASK   0x1Fu
#define OT_CAN_NODE_MAX   63u

typedef struct {
    uint16_t id; /* 11-bit identifier */
    uint8_t len; /* 0..8 */
    uint8_t data[8];
} ot_can_frame_t;

static inline uint16_t ot_can_id(uint8_t node, uint16_t cmd)
{
    return (uint16_t)(((uint16_t)node << OT_CAN_NODE_SHIFT) | (cmd & OT_CAN_CMD_MASK));
}

static inline uint8_t ot_can_node_of(uint16_t id)
{
    return (uint8_t)(id >> OT_CAN_NODE_SHIFT);
}

static inline uint16_t ot_can_cmd_of(uint16_t id)
{
    return (uint16_t)(id & OT_CAN_CMD_MASK);
}

#endif /* OT_CAN_FRAME_H */
