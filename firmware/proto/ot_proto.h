/* ot_proto.h: the protocol every link shares: validation into the core's formats, the repeat
 * filter, all-or-nothing path assembly, sequence checks and replay. Formats: those of ot_msg.h. */
#ifndef OT_PROTO_H
#define OT_PROTO_H

#include "ot_app.h"
#include "ot_msg.h"

typedef struct {
    ot_app_t *app;
    ot_msg_config_t last_config; /* to drop the bench's repeats of one configuration */
    uint8_t have_config;
    ot_path_t staged;          /* the path being uploaded */
    int32_t staged_n;          /* segments announced */
    int32_t staged_next;       /* index of the next expected segment */
    uint8_t staging;           /* an upload is open */
    uint8_t staged_bad;        /* a segment was refused or out of order: the upload is void */
    ot_msg_bridges_t last_cmd; /* the last reply, for a repeated sample */
    ot_msg_telemetry_t last_tel;
    int32_t last_seq;
    uint8_t have_last;
} ot_proto_t;

typedef enum {
    OT_PROTO_CONTINUE = 0,
    OT_PROTO_STOP = 1 /* a stop arrived: the bridges are off */
} ot_proto_result_t;

/* Binds the application (initialised by the caller); nothing is configured yet. */
ot_err_t ot_proto_init(ot_proto_t *p, ot_app_t *app);

/* Handles one message from the link; replies to a sample go out through ot_link.h.
 * A repeated sample (same seq) is answered with the stored reply; an older one is ignored; a
 * gap is reported (OT_STATUS_ERR_SEQ) without disarming, since the counters are absolute.
 * A path that arrives while a waypoint run is configured replaces that run's path (so a path
 * that trails its configuration still takes effect). */
ot_proto_result_t ot_proto_handle(ot_proto_t *p, const ot_msg_t *m);

/* The configuration of a message in the core's formats (heading wrapped, robust 0 or 1). */
void ot_proto_config_to_app(const ot_msg_config_t *m, ot_app_config_t *cfg);

#endif /* OT_PROTO_H */
