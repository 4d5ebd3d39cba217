/* ot_link_lcm.c: ot_link.h over LCM for the bench. Samples and commands arrive as sensors_t,
 * run_control_t, path_t and plan_t; the replies leave as actuators_t and telemetry_t, the build's facts as firmware_facts_t. This is a host
 * process; the conversions between the bench's messages and the records of ot_msg.h are
 * ot_lcm_codec.c's, shared with the SIL link. */
#define _POSIX_C_SOURCE 200809L
#include "ot_link_lcm.h"

#include <stdio.h>
#include <string.h>

#include <lcm/lcm.h>

#include "ot_board.h"
#include "ot_facts.h"
#include "ot_lcm_codec.h"
#include "ot_link.h"
#include "ot_verify.h"

#define CHANNEL_MAX 160
#define TX_MAX      1024

static struct {
    lcm_t *lcm;
    char ch_sensors[CHANNEL_MAX], ch_actuators[CHANNEL_MAX], ch_telemetry[CHANNEL_MAX], ch_facts[CHANNEL_MAX];
    char ch_run[CHANNEL_MAX], ch_path[CHANNEL_MAX], ch_plan[CHANNEL_MAX];
    ot_lcm_codec_t codec;
    int codec_ready;
    int failed;
    uint8_t tx[TX_MAX]; /* encode buffer: no allocation per step */
} g;

static const char *g_url;
static const char *g_prefix;

static ot_lcm_codec_t *codec(void)
{
    if (!g.codec_ready) {
        ot_lcm_codec_init(&g.codec);
        g.codec_ready = 1;
    }
    return &g.codec;
}

void ot_link_lcm_set_session(uint64_t session)
{
    ot_lcm_codec_pin_session(codec(), session);
}

void ot_link_lcm_configure(const char *lcm_url, const char *prefix)
{
    g_url = lcm_url;
    g_prefix = prefix;
}

const char *ot_link_name(void)
{
    return "lcm";
}

static int channel(char *dst, const char *suffix)
{
    const int n = snprintf(dst, CHANNEL_MAX, "%s%s", g_prefix, suffix);
    return (n > 0) && (n < CHANNEL_MAX);
}

static void on_sensors(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    ot_lcm_codec_put(codec(), OT_LCM_SENSORS, rbuf->data, rbuf->data_size);
}

static void on_run(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    ot_lcm_codec_put(codec(), OT_LCM_RUN, rbuf->data, rbuf->data_size);
}

static void on_path(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    ot_lcm_codec_put(codec(), OT_LCM_PATH, rbuf->data, rbuf->data_size);
}

static void on_plan(const lcm_recv_buf_t *rbuf, const char *ch, void *user)
{
    (void)ch;
    (void)user;
    ot_lcm_codec_put(codec(), OT_LCM_PLAN, rbuf->data, rbuf->data_size);
}

ot_err_t ot_link_init(void)
{
    OT_VERIFY_PTR(g_url);
    OT_VERIFY_PTR(g_prefix);
    if (!(channel(g.ch_sensors, "SENSORS") && channel(g.ch_actuators, "ACTUATORS")
          && channel(g.ch_telemetry, "TELEMETRY") && channel(g.ch_facts, "FACTS") && channel(g.ch_run, "RUN")
          && channel(g.ch_path, "PATH") && channel(g.ch_plan, "PLAN"))) {
        fprintf(stderr, "error: --prefix is too long: channel names hold %d characters\n", CHANNEL_MAX - 1);
        return OT_ERR_ARG;
    }
    g.lcm = lcm_create(g_url);
    if (g.lcm == NULL) {
        fprintf(stderr, "error: cannot open LCM at '%s'\n", g_url);
        return OT_ERR_STATE;
    }
    lcm_subscribe(g.lcm, g.ch_sensors, on_sensors, NULL);
    lcm_subscribe(g.lcm, g.ch_run, on_run, NULL);
    lcm_subscribe(g.lcm, g.ch_path, on_path, NULL);
    lcm_subscribe(g.lcm, g.ch_plan, on_plan, NULL);
    /* Once subscribed (LCM's self-test, which drops what arrives meanwhile, is over), the build's
     * facts: the bench sends the run's first messages only once it has heard them. */
    ot_msg_facts_t f;
    ot_facts_get(&f);
    ot_link_send_facts(&f);
    return OT_OK;
}

ot_err_t ot_link_receive(ot_msg_t *msg, uint32_t wait_us)
{
    if (ot_link_lcm_take(msg)) {
        return OT_OK;
    }
    /* Block in lcm_handle: the posix board's clock moves only with the plant's messages
     * (samples and clock ticks), so no timeout can fall due between them, and a wait would
     * cost one more system call per message. */
    (void)wait_us;
    if (lcm_handle(g.lcm) != 0) {
        fprintf(stderr, "error: LCM receive failed\n");
        return OT_ERR_STATE;
    }
    if (!ot_link_lcm_take(msg)) {
        msg->kind = OT_MSG_NONE;
    }
    return OT_OK;
}

static void publish(const char *ch, int len)
{
    if (g.lcm == NULL) {
        return; /* no bus: a message injected without one (ot_link_lcm_inject) has no reply */
    }
    if ((len > 0) && (lcm_publish(g.lcm, ch, g.tx, (unsigned)len) != 0)) {
        g.failed = 1;
    }
}

void ot_link_send_bridges(const ot_msg_bridges_t *cmd)
{
    publish(g.ch_actuators, ot_lcm_codec_actuators(codec(), cmd, g.tx, TX_MAX));
}

void ot_link_send_telemetry(const ot_msg_telemetry_t *t)
{
    publish(g.ch_telemetry, ot_lcm_codec_telemetry(codec(), t, g.tx, TX_MAX));
}

void ot_link_send_facts(const ot_msg_facts_t *f)
{
    publish(g.ch_facts, ot_lcm_codec_facts(codec(), f, (int64_t)ot_board_time_us(), g.tx, TX_MAX));
}

void ot_link_session(uint64_t session)
{
    (void)session; /* every LCM message carries its session: nothing is implied */
}

void ot_link_deinit(void)
{
    if (g.lcm != NULL) {
        lcm_destroy(g.lcm);
        g.lcm = NULL;
    }
}

int ot_link_lcm_failed(void)
{
    return g.failed;
}

uint32_t ot_link_lcm_refused(void)
{
    return codec()->refused;
}

void ot_link_lcm_inject(const char *suffix, const void *data, uint32_t size)
{
    ot_lcm_codec_t *c = codec();
    c->have_msg = 0;
    if (strcmp(suffix, "SENSORS") == 0) {
        ot_lcm_codec_put(c, OT_LCM_SENSORS, data, size);
    } else if (strcmp(suffix, "RUN") == 0) {
        ot_lcm_codec_put(c, OT_LCM_RUN, data, size);
    } else if (strcmp(suffix, "PATH") == 0) {
        ot_lcm_codec_put(c, OT_LCM_PATH, data, size);
    } else if (strcmp(suffix, "PLAN") == 0) {
        ot_lcm_codec_put(c, OT_LCM_PLAN, data, size);
    }
}

int ot_link_lcm_take(ot_msg_t *msg)
{
    return ot_lcm_codec_take(codec(), msg);
}
