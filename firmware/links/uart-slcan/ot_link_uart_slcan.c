/* ot_link_uart_slcan.c: ot_link.h over a serial port of the board in SLCAN framing: the MCU is
 * the SLCAN device, each line one CAN frame of hil/msg/omnitrack.dbc. The frames and their checks
 * are the portable codec's (firmware/can); the bytes move through the STM32F405 board's USART
 * rings. Runs in the control tick's context: it never waits, whatever wait_us says. */
#include "ot_link_uart_slcan.h"

#include "ot_board.h"
#include "ot_board_stm32f405.h"
#include "ot_can_codec.h"
#include "ot_gains.h"
#include "ot_link.h"
#include "ot_protocol.h"
#include "ot_slcan.h"

#define HEARTBEAT_US   100000u
/* Bytes parsed per call at most, so a flood cannot hold the tick (a frame line is 21 bytes). */
#define BYTES_PER_CALL 256u

static struct {
    ot_link_uart_slcan_options_t opt;
    ot_slcan_parser_t parser;
    ot_can_codec_t codec;
    uint8_t state; /* HEARTBEAT.state */
    uint32_t last_status;
    uint64_t last_heartbeat_us;
    uint32_t slcan_refused;
    uint32_t refused_reported;
    uint32_t tx_dropped;
} g OT_STM32_HOT; /* per-tick state: in the CCM with the loop's (stm32f405.ld) */

void ot_link_uart_slcan_configure(const ot_link_uart_slcan_options_t *opt)
{
    g.opt = *opt;
}

const char *ot_link_name(void)
{
    return "uart-slcan";
}

ot_err_t ot_link_init(void)
{
    if (g.opt.node > OT_CAN_NODE_MAX) {
        return OT_ERR_ARG;
    }
    ot_can_codec_init(&g.codec, g.opt.node, g.opt.telemetry_every, ot_gains_compiled.control_period_us);
    g.codec.session = g.opt.session;
    ot_slcan_init(&g.parser);
    g.state = 0u;
    g.last_status = 0u;
    g.last_heartbeat_us = 0u;
    ot_stm32_serial_init();
    return OT_OK;
}

static void write_text(const char *text, size_t n)
{
    if (ot_stm32_serial_write(text, n) != n) {
        g.tx_dropped++; /* all or nothing: a line is never cut */
    }
}

static void send_frames(const ot_can_frame_t *f, unsigned n)
{
    char text[4u * OT_SLCAN_FRAME_TEXT_MAX];
    size_t len = 0u;
    for (unsigned k = 0; (k < n) && (k < 4u); k++) {
        len += ot_slcan_format(&f[k], text + len, sizeof text - len);
    }
    if (len > 0u) {
        write_text(text, len);
    }
}

static void heartbeat(void)
{
    ot_can_frame_t f;
    const uint8_t shown = ((g.last_status & OT_STATUS_FAILSAFE) != 0u) ? 4u : g.state;
    ot_can_encode_heartbeat(&g.codec, shown, g.last_status, &f);
    send_frames(&f, 1u);
}

static void note_message(const ot_msg_t *m)
{
    switch (m->kind) {
    case OT_MSG_CONFIG:
        g.state = 1u;
        break;
    case OT_MSG_SAMPLE:
        g.state = 2u;
        break;
    case OT_MSG_STOP:
        g.state = 3u;
        heartbeat();
        break;
    default:
        break;
    }
}

ot_err_t ot_link_receive(ot_msg_t *msg, uint32_t wait_us)
{
    (void)wait_us; /* called from the tick: whatever is buffered, no waiting */
    msg->kind = OT_MSG_NONE;
    const uint64_t now = ot_board_time_us();
    if (now - g.last_heartbeat_us >= HEARTBEAT_US) {
        g.last_heartbeat_us = now;
        heartbeat();
    }
    for (unsigned n = 0; n < BYTES_PER_CALL; n++) {
        const int c = ot_stm32_serial_getc();
        if (c < 0) {
            break;
        }
        ot_can_frame_t f;
        switch (ot_slcan_feed(&g.parser, (uint8_t)c, &f)) {
        case OT_SLCAN_FRAME:
            if (ot_can_decode(&g.codec, &f, msg)) {
                note_message(msg);
                return OT_OK;
            }
            break;
        case OT_SLCAN_VERSION:
            write_text("V1013\r", 6u);
            break;
        case OT_SLCAN_SERIAL:
            write_text("NOT01\r", 6u);
            break;
        case OT_SLCAN_OPEN:
        case OT_SLCAN_CLOSE:
        case OT_SLCAN_SETUP:
        case OT_SLCAN_OK_OTHER:
            write_text("\r", 1u);
            break;
        case OT_SLCAN_REFUSED:
            g.slcan_refused++;
            write_text("\a", 1u);
            break;
        case OT_SLCAN_EMPTY:
        case OT_SLCAN_NONE:
        default:
            break;
        }
    }
    return OT_OK;
}

void ot_link_send_bridges(const ot_msg_bridges_t *cmd)
{
    ot_can_frame_t f;
    ot_can_encode_bridges(&g.codec, cmd, ot_board_pwm_period(), &f);
    const int tripped_now =
        ((cmd->status & OT_STATUS_FAILSAFE) != 0u) && ((g.last_status & OT_STATUS_FAILSAFE) == 0u);
    g.last_status = cmd->status;
    send_frames(&f, 1u);
    if (tripped_now || (cmd->seq == OT_ACTUATORS_UNSOLICITED_SEQ)) {
        heartbeat();
    }
}

void ot_link_send_telemetry(const ot_msg_telemetry_t *t)
{
    ot_msg_telemetry_t tel = *t;
    const uint32_t refused = g.codec.refused + g.slcan_refused;
    if (refused != g.refused_reported) {
        tel.status |= OT_STATUS_LINK_REFUSED;
        g.refused_reported = refused;
    }
    g.last_status = tel.status;
    ot_can_frame_t f[4];
    const unsigned n = ot_can_encode_telemetry(&g.codec, &tel, f);
    send_frames(f, n);
}

void ot_link_deinit(void)
{
    /* The port stays open: the MCU has nothing to release. */
}
