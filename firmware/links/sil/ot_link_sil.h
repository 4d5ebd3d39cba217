/* ot_link_sil.h: the SIL link: the firmware in the plant's process. The plant hands each raw
 * LCM message (its own samples, the bench's RUN, PATH and STOP) to ot_link_sil_deliver, which
 * converts it with the LCM link's codec and runs the protocol on every record it yields, as
 * ot_loop_lockstep does; the replies come back, LCM-encoded, through the sink. No transport, no
 * thread, no heap. Formats: those of ot_lcm_codec.h. */
#ifndef OT_LINK_SIL_H
#define OT_LINK_SIL_H

#include <stdint.h>

#include "ot_lcm_codec.h"
#include "ot_loop.h"

/* Where a reply goes: the channel suffix (ACTUATORS, TELEMETRY or FACTS) and the encoded message. */
typedef void (*ot_link_sil_sink_fn)(void *ctx, const char *suffix, const uint8_t *data, uint32_t size);

/* Before ot_link_sil_start: the sink of the replies; ctx is passed back to it. */
void ot_link_sil_set_sink(ot_link_sil_sink_fn fn, void *ctx);

/* The session stamped on every reply; unset, that of the last run_control_t. */
void ot_link_sil_set_session(uint64_t session);

/* Brings up board, link, application and protocol for the lock-step (l's options set by the
 * caller, ot_run_options). OT_OK, or an error with l->failed naming the part. */
ot_err_t ot_link_sil_start(ot_loop_t *l);

/* One raw message on channel `in`: handled as the LCM link would receive it. Returns 1 once the
 * protocol has taken a stop (the firmware then answers nothing more), else 0. */
int ot_link_sil_deliver(ot_loop_t *l, ot_lcm_in_t in, const void *data, uint32_t size);

/* Nonzero once a stop was handled. */
int ot_link_sil_stopped(void);

/* Messages refused before decoding (a size or a length field that does not add up). */
uint32_t ot_link_sil_refused(void);

/* Bridges off, link released. */
void ot_link_sil_stop(void);

#endif /* OT_LINK_SIL_H */
