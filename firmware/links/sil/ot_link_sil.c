/* ot_link_sil.c: ot_link.h for the firmware in the plant's process (ot_link_sil.h). */
#include "ot_link_sil.h"

#include "ot_board.h"
#include "ot_link.h"
#include <stddef.h>

#include "ot_verify.h"

#define TX_MAX 1024

static struct {
    ot_lcm_codec_t codec;
    int codec_ready;
    ot_link_sil_sink_fn sink;
    void *ctx;
    int started;
    int stopped;
    uint8_t tx[TX_MAX]; /* encode buffer: no allocation per step */
} g;

static ot_lcm_codec_t *codec(void)
{
    if (!g.codec_ready) {
        ot_lcm_codec_init(&g.codec);
        g.codec_ready = 1;
    }
    return &g.codec;
}

void ot_link_sil_set_sink(ot_link_sil_sink_fn fn, void *ctx)
{
    g.sink = fn;
    g.ctx = ctx;
}

void ot_link_sil_set_session(uint64_t session)
{
    ot_lcm_codec_pin_session(codec(), session);
}

const char *ot_link_name(void)
{
    return "sil";
}

ot_err_t ot_link_init(void)
{
    OT_VERIFY_PTR(g.sink);
    (void)codec();
    return OT_OK;
}

ot_err_t ot_link_receive(ot_msg_t *msg, uint32_t wait_us)
{
    (void)wait_us; /* nothing arrives while the firmware runs: the plant delivers in between */
    OT_VERIFY_PTR(msg);
    if (!ot_lcm_codec_take(codec(), msg)) {
        msg->kind = OT_MSG_NONE;
    }
    return OT_OK;
}

static void emit(const char *suffix, int len)
{
    if ((g.sink != NULL) && (len > 0) && (len <= TX_MAX)) {
        g.sink(g.ctx, suffix, g.tx, (uint32_t)len);
    }
}

void ot_link_send_bridges(const ot_msg_bridges_t *cmd)
{
    emit("ACTUATORS", ot_lcm_codec_actuators(codec(), cmd, g.tx, TX_MAX));
}

void ot_link_send_telemetry(const ot_msg_telemetry_t *t)
{
    emit("TELEMETRY", ot_lcm_codec_telemetry(codec(), t, g.tx, TX_MAX));
}

void ot_link_send_facts(const ot_msg_facts_t *f)
{
    emit("FACTS", ot_lcm_codec_facts(codec(), f, (int64_t)ot_board_time_us(), g.tx, TX_MAX));
}

void ot_link_session(uint64_t session)
{
    (void)session; /* every LCM message carries its session: nothing is implied */
}

void ot_link_deinit(void) {}

ot_err_t ot_link_sil_start(ot_loop_t *l)
{
    OT_VERIFY_PTR(l);
    /* The posix board's readings are the link's samples: this is the lock-step bring-up. */
    OT_VERIFY(ot_board_sensors() == OT_BOARD_SENSORS_LINK, OT_ERR_STATE);
    OT_VERIFY_OK(ot_loop_timer_init(l));
    g.started = 1;
    g.stopped = 0;
    return OT_OK;
}

int ot_link_sil_deliver(ot_loop_t *l, ot_lcm_in_t in, const void *data, uint32_t size)
{
    if ((l == NULL) || !g.started || g.stopped) {
        return g.stopped;
    }
    ot_lcm_codec_put(codec(), in, data, size);
    /* As ot_loop_lockstep: each received message is handled and the watchdog polled; one that
     * yields no record (refused, or of no type) is handled as OT_MSG_NONE. */
    ot_msg_t m;
    if (!ot_lcm_codec_take(codec(), &m)) {
        m.kind = OT_MSG_NONE;
    }
    for (;;) {
        if (ot_proto_handle(&l->proto, &m) == OT_PROTO_STOP) {
            g.stopped = 1;
            ot_board_bridges_off();
            break;
        }
        ot_proto_poll(&l->proto);
        if (!ot_lcm_codec_take(codec(), &m)) {
            break;
        }
    }
    return g.stopped;
}

int ot_link_sil_stopped(void)
{
    return g.stopped;
}

uint32_t ot_link_sil_refused(void)
{
    return codec()->refused;
}

void ot_link_sil_stop(void)
{
    ot_board_bridges_off();
    ot_link_deinit();
    g.started = 0;
}
