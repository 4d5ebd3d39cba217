/* ot_loop.c: the lock-step event loop and the timer-driven control tick. */
#include "ot_loop.h"

#include "ot_board.h"
#include "ot_link.h"
#include "ot_verify.h"

static ot_err_t bring_up(ot_loop_t *l, int timer)
{
    OT_VERIFY_PTR(l);
    l->stopped = 0;
    l->tick_seq = 0;
    l->failed = OT_LOOP_FAILED_BOARD;
    OT_VERIFY_OK(ot_board_init());
    ot_board_bridges_off();
    l->failed = OT_LOOP_FAILED_LINK;
    OT_VERIFY_OK(ot_link_init());
    l->failed = OT_LOOP_FAILED_APP;
    OT_VERIFY_OK(ot_app_init(&l->app));
    if (l->safety_given) {
        OT_VERIFY_OK(ot_app_set_safety(&l->app, &l->safety));
    } else if (timer) {
        ot_safety_config_t cfg;
        ot_app_safety_defaults(&l->app, &cfg);
        cfg.link_timeout_us = OT_APP_HEARTBEAT_TIMEOUT_US;
        OT_VERIFY_OK(ot_app_set_safety(&l->app, &cfg));
    }
    OT_VERIFY_OK(ot_proto_init(&l->proto, &l->app));
    if (l->session_given) {
        ot_proto_set_session(&l->proto, l->session);
    }
    l->failed = OT_LOOP_FAILED_NONE;
    return OT_OK;
}

int ot_loop_lockstep(ot_loop_t *l)
{
    if (bring_up(l, 0) != OT_OK) {
        ot_board_bridges_off();
        ot_link_deinit();
        return 1;
    }
    int rc = 0;
    /* Waiting at most a period, the watchdog trips within two of its timeout. */
    const uint32_t wait_us = ot_app_control_period_us(&l->app);
    for (;;) {
        ot_msg_t m;
        if (ot_link_receive(&m, wait_us) != OT_OK) {
            l->failed = OT_LOOP_FAILED_RECEIVE;
            rc = 1;
            break;
        }
        if (ot_proto_handle(&l->proto, &m) == OT_PROTO_STOP) {
            break;
        }
        ot_proto_poll(&l->proto);
    }
    ot_board_bridges_off();
    ot_link_deinit();
    return rc;
}

ot_err_t ot_loop_timer_init(ot_loop_t *l)
{
    /* A board with counters of its own is supervised as a timer board: the bench's heartbeat is
     * its contact, and samples are refused. One whose readings are the link's samples (a PIL
     * image) is supervised as the lock-step bench is: the samples are watched. */
    const int counters = (ot_board_sensors() == OT_BOARD_SENSORS_COUNTERS);
    const ot_err_t err = bring_up(l, counters);
    ot_proto_set_own_counters(&l->proto, counters);
    if (err != OT_OK) {
        ot_board_bridges_off();
    }
    return err;
}

/* A board whose readings are the link's samples: each sample steps the law inside the protocol,
 * and the watchdog is polled after every message, as ot_loop_lockstep does. */
static void tick_on_samples(ot_loop_t *l)
{
    for (unsigned n = 0; n < OT_LOOP_MSGS_PER_TICK; n++) {
        ot_msg_t m;
        if ((ot_link_receive(&m, 0u) != OT_OK) || (m.kind == OT_MSG_NONE)) {
            break;
        }
        if (ot_proto_handle(&l->proto, &m) == OT_PROTO_STOP) {
            l->stopped = 1;
            return;
        }
        ot_proto_poll(&l->proto);
    }
}

void ot_loop_tick(void *ctx)
{
    ot_loop_t *l = (ot_loop_t *)ctx;
    if (l->stopped) {
        ot_board_bridges_off();
        return;
    }
    if (!ot_proto_refuses_samples(&l->proto)) {
        tick_on_samples(l);
        return;
    }
    for (unsigned n = 0; n < OT_LOOP_MSGS_PER_TICK; n++) {
        ot_msg_t m;
        if ((ot_link_receive(&m, 0u) != OT_OK) || (m.kind == OT_MSG_NONE)) {
            break;
        }
        const uint32_t runs = ot_proto_configurations(&l->proto);
        if (ot_proto_handle(&l->proto, &m) == OT_PROTO_STOP) {
            l->stopped = 1;
            return;
        }
        if (ot_proto_configurations(&l->proto) != runs) {
            l->tick_seq = 0; /* a new run, not a repeat of the configuration */
        }
        if ((m.kind == OT_MSG_CONFIG) && ot_app_configured(&l->app)) {
            /* The bench is alive from its configuration on: a bench that dies before its
             * first heartbeat still trips the watchdog. */
            ot_app_contact(&l->app, ot_board_time_us());
        }
    }
    const uint64_t now = ot_board_time_us();
    (void)ot_app_poll(&l->app, now); /* the heartbeat watchdog; the step below holds the safe state */
    uint32_t enc[3];
    ot_board_encoders_read(enc);
    const ot_app_out_t *o = ot_app_step(&l->app, enc, (int64_t)now);
    /* The protocol's idea of the run: a run the tick drives is live as a lock-step one is, so a
     * configuration or a session is not changed under it (ot_proto.c, live()). */
    const int configured = ot_app_configured(&l->app);
    ot_proto_ticked(&l->proto, &o->cmd, configured);
    if (configured) {
        ot_msg_telemetry_t tel = o->tel;
        tel.seq = l->tick_seq;
        l->tick_seq = (l->tick_seq < INT32_MAX) ? (l->tick_seq + 1) : l->tick_seq;
        ot_link_send_telemetry(&tel);
    }
}
