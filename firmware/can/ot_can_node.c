/* ot_can_node.c: the state every CAN link keeps for its node, and when it owes a heartbeat. */
#include "ot_can_node.h"

#include "ot_protocol.h"

void ot_can_node_init(ot_can_node_t *n)
{
    n->state = OT_CAN_STATE_IDLE;
    n->last_status = 0u;
    n->refused_reported = 0u;
    n->last_heartbeat_us = 0;
}

int ot_can_node_note(ot_can_node_t *n, const ot_msg_t *m)
{
    switch (m->kind) {
    case OT_MSG_CONFIG:
        n->state = OT_CAN_STATE_CONFIGURED;
        return 0;
    case OT_MSG_SAMPLE:
        n->state = OT_CAN_STATE_RUNNING;
        return 0;
    case OT_MSG_STOP:
        n->state = OT_CAN_STATE_STOPPED;
        return 1;
    default:
        return 0;
    }
}

int ot_can_node_heartbeat_due(ot_can_node_t *n, int64_t now_us)
{
    /* The difference in unsigned arithmetic: any two times, however far apart, never overflow. */
    const uint64_t since = (uint64_t)now_us - (uint64_t)n->last_heartbeat_us;
    if ((now_us < n->last_heartbeat_us) || (since < (uint64_t)OT_CAN_HEARTBEAT_US)) {
        return 0;
    }
    n->last_heartbeat_us = now_us;
    return 1;
}

static int trips(const ot_can_node_t *n, uint32_t status)
{
    return ((status & OT_STATUS_FAILSAFE) != 0u) && ((n->last_status & OT_STATUS_FAILSAFE) == 0u);
}

int ot_can_node_bridges(ot_can_node_t *n, const ot_msg_bridges_t *cmd)
{
    const int tripped_now = trips(n, cmd->status);
    n->last_status = cmd->status;
    return tripped_now || (cmd->seq == OT_ACTUATORS_UNSOLICITED_SEQ);
}

int ot_can_node_telemetry(ot_can_node_t *n, ot_msg_telemetry_t *tel, uint32_t refused)
{
    /* A refused frame is never acted on, but the status says one came since the last step. */
    if (refused != n->refused_reported) {
        tel->status |= OT_STATUS_LINK_REFUSED;
        n->refused_reported = refused;
    }
    const int tripped_now = trips(n, tel->status);
    n->last_status = tel->status;
    return tripped_now;
}

void ot_can_node_heartbeat(const ot_can_node_t *n, ot_can_codec_t *c, ot_can_frame_t *out)
{
    const uint8_t state =
        ((n->last_status & OT_STATUS_FAILSAFE) != 0u) ? (uint8_t)OT_CAN_STATE_FAILSAFE : n->state;
    ot_can_encode_heartbeat(c, state, n->last_status, out);
}
