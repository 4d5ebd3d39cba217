/* ot_link.h: what a link provides: the run's messages in, the bridge command and telemetry out.
 * Formats: the records of ot_msg.h; a link converts only between them and its own encoding. */
#ifndef OT_LINK_H
#define OT_LINK_H

#include "ot_msg.h"

/* Each link implements exactly this set; the build compiles in one link (firmware/links/). */
ot_err_t ot_link_init(void);    /* open the transport; nothing is sent */
const char *ot_link_name(void); /* the link folder's name */
ot_err_t ot_link_receive(
    ot_msg_t *msg,
    uint32_t wait_us); /* the next message; OT_MSG_NONE if none came within wait_us of board time */
void ot_link_send_bridges(const ot_msg_bridges_t *cmd); /* the command that answers cmd->seq */
/* One step's report; may drop it, must not block long. */
void ot_link_send_telemetry(const ot_msg_telemetry_t *t);
/* What the firmware was built for, in answer to each configuration while disarmed. */
void ot_link_send_facts(const ot_msg_facts_t *f);
/* The protocol adopted this session: a link whose frames carry it implicitly (CAN's CRCs)
 * checks and seals with it. */
void ot_link_session(uint64_t session);
void ot_link_deinit(void); /* release the transport */

#endif /* OT_LINK_H */
