/* ot_proto.h: the protocol every link shares: validation into the core's formats, the repeat
 * filter, all-or-nothing path and plan assembly, sequence checks and replay. Formats: those of ot_msg.h. */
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
    ot_plan_t plan_staged;     /* the timing plan being uploaded */
    int32_t plan_n;            /* knots announced */
    int32_t plan_next;         /* the next expected knot */
    uint8_t plan_staging;      /* a plan upload is open */
    uint8_t plan_bad;          /* a part was refused or out of order: the upload is void */
    ot_msg_bridges_t last_cmd; /* the last reply, for a repeated sample */
    ot_msg_telemetry_t last_tel;
    uint32_t last_encoder[3]; /* the answered sample's counters: a different repeat is a second sender */
    int32_t last_seq;
    int64_t last_utime_us; /* the answered sample's time, for the supervisor's unsolicited command */
    uint8_t have_last;
    uint64_t session;       /* the run's identifier; messages with another are foreign */
    uint8_t session_pinned; /* set by the port (ot_proto_set_session): never adopted from a message */
    uint8_t have_session;
    uint32_t foreign;          /* messages refused: another session, a second sender, or a change mid-run */
    uint32_t stale;            /* samples older than the last answered one (reordered or repeated late) */
    uint8_t foreign_since;     /* a foreign message came since the last reply: report it once */
    uint32_t configurations;   /* configurations accepted (repeats not counted): runs started */
    uint8_t heartbeat_contact; /* a heartbeat feeds the watchdog: a timer board's (lock-step
                                  watches the samples, which a heartbeat must not stand in for) */
    uint8_t samples_refused;   /* the board reads its own encoders: a sample or a clock tick from a
                                  link is foreign (a bus must not speak for the encoders) */
} ot_proto_t;

typedef enum {
    OT_PROTO_CONTINUE = 0,
    OT_PROTO_STOP = 1 /* a stop arrived: the bridges are off */
} ot_proto_result_t;

/* Binds the application (initialised by the caller); nothing is configured yet. */
ot_err_t ot_proto_init(ot_proto_t *p, ot_app_t *app);

/* A board that reads its own encoders (counters != 0): a heartbeat feeds the watchdog, and a
 * sample or a clock tick from the link is foreign. Otherwise the samples are watched. */
void ot_proto_set_own_counters(ot_proto_t *p, int counters);

/* Whether samples from the link are refused (ot_proto_set_own_counters). */
int ot_proto_refuses_samples(const ot_proto_t *p);

/* A step the board's tick drove (not a sample's): its command is the protocol's last, and a
 * configured run is live, so a configuration or a session is not changed under it. */
void ot_proto_ticked(ot_proto_t *p, const ot_msg_bridges_t *cmd, int configured);

/* The configurations accepted so far (repeats not counted): the runs started. */
uint32_t ot_proto_configurations(const ot_proto_t *p);

/* Fixes the run's session identifier (the bench chose it at random). Without it, the first
 * configuration accepted while disarmed sets the session, or a session the bench announces
 * (OT_MSG_SESSION) while the run is not live; either is passed down with ot_link_session. */
void ot_proto_set_session(ot_proto_t *p, uint64_t session);

/* The link watchdog, between messages: at board time, trips when no sample came for the link
 * timeout, and reports the safe state at once as an unsolicited bridge command
 * (seq OT_ACTUATORS_UNSOLICITED_SEQ, utime the sample time the firmware's own clock reached). */
void ot_proto_poll(ot_proto_t *p);

/* Handles one message from the link; replies to a sample go out through ot_link.h.
 * A message of another session is refused and counted (OT_STATUS_FOREIGN on the next reply).
 * A repeated sample (same seq, same counters) is answered with the stored reply; the same seq
 * with other counters is a second sender on the sensor path, and trips the supervisor
 * (OT_STATUS_FAULT_CONFLICT); an older one is ignored; a gap is reported (OT_STATUS_ERR_SEQ)
 * without disarming, since the counters are absolute.
 * A configuration or path changes the run only while it is disarmed: before its first live
 * step, or after a fault. A path that arrives while a waypoint run is configured and not yet
 * live replaces that run's path (so a path that trails its configuration still takes effect). */
ot_proto_result_t ot_proto_handle(ot_proto_t *p, const ot_msg_t *m);

/* The configuration of a message in the core's formats (heading wrapped, robust 0 or 1). */
void ot_proto_config_to_app(const ot_msg_config_t *m, ot_app_config_t *cfg);

#endif /* OT_PROTO_H */
