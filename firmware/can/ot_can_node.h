/* ot_can_node.h: what every CAN link keeps about the controller node it speaks for, whatever its
 * transport: HEARTBEAT's state, the last status sent, the refusals already flagged, and when a
 * heartbeat is due. Formats: OT_STATUS_* bits, microseconds of the caller's clock. */
#ifndef OT_CAN_NODE_H
#define OT_CAN_NODE_H

#include "ot_can_codec.h"

/* A heartbeat at least this often while the link is in use (the DBC's HEARTBEAT cycle). */
#define OT_CAN_HEARTBEAT_US 100000

/* HEARTBEAT.state: 0 idle, 1 configured, 2 running, 3 stopped; 4 while the failsafe holds. */
#define OT_CAN_STATE_IDLE       0u
#define OT_CAN_STATE_CONFIGURED 1u
#define OT_CAN_STATE_RUNNING    2u
#define OT_CAN_STATE_STOPPED    3u
#define OT_CAN_STATE_FAILSAFE   4u

typedef struct {
    uint8_t state;             /* OT_CAN_STATE_IDLE .. _STOPPED, from the messages delivered */
    uint32_t last_status;      /* the status of the last BRIDGES or TEL_STEP sent */
    uint32_t refused_reported; /* refusals already flagged in a TEL_STEP status */
    int64_t last_heartbeat_us; /* when the last timed heartbeat fell due */
} ot_can_node_t;

void ot_can_node_init(ot_can_node_t *n);

/* A message the link is about to deliver: configuration, sample and stop move the state. Returns
 * 1 when a heartbeat must follow at once (a stop: the bench hears the state change). */
int ot_can_node_note(ot_can_node_t *n, const ot_msg_t *m);

/* 1 when OT_CAN_HEARTBEAT_US of now_us have passed since the last timed heartbeat, which is
 * then counted from now_us; the first falls due OT_CAN_HEARTBEAT_US after 0. now_us is the link's
 * clock: a lock-step board's sample time, or a timer board's own. */
int ot_can_node_heartbeat_due(ot_can_node_t *n, int64_t now_us);

/* A bridge command going out: keeps its status. Returns 1 when a heartbeat must follow it: the
 * failsafe tripped with this command (the bench hears of it at once), or the command answers no
 * sample (a clock tick's or the supervisor's), so no TEL_STEP carries its status. */
int ot_can_node_bridges(ot_can_node_t *n, const ot_msg_bridges_t *cmd);

/* A step's telemetry going out: sets OT_STATUS_LINK_REFUSED in tel->status when `refused` (the
 * link's total of refused frames and lines) moved since the last TEL_STEP, and keeps the status.
 * Returns 1 when a heartbeat must follow: the failsafe shows here first (a timer board's tick
 * sends telemetry but no bridge command). */
int ot_can_node_telemetry(ot_can_node_t *n, ot_msg_telemetry_t *tel, uint32_t refused);

/* HEARTBEAT with the node's state (OT_CAN_STATE_FAILSAFE while the last status says the failsafe
 * holds), the last status and the codec's refusals. */
void ot_can_node_heartbeat(const ot_can_node_t *n, ot_can_codec_t *c, ot_can_frame_t *out);

#endif /* OT_CAN_NODE_H */
