/* ot_link_uart_slcan.c: ot_link.h over a serial port of the board in SLCAN framing: the MCU is
 * the SLCAN device, each line one CAN frame of hil/msg/omnitrack.dbc. The frames and their checks
 * are the portable codec's (firmware/can); the bytes move through the STM32F405 board's USART
 * rings. Runs in the control tick's context: it never waits, whatever wait_us says. */
#include "ot_link_uart_slcan.h"

#include "ot_board.h"
#include "ot_board_stm32f405.h"
#include "ot_can_codec.h"
#include "ot_can_node.h"
#include "ot_gains.h"
#include "ot_link.h"
#include "ot_slcan.h"

/* Bytes parsed per call at most, so a flood cannot hold the tick (a frame line is 21 bytes). */
#define BYTES_PER_CALL 256u

static struct {
    ot_link_uart_slcan_options_t opt;
    ot_slcan_parser_t parser;
    ot_can_codec_t codec;
    ot_can_node_t node; /* HEARTBEAT's state, the last status, when a heartbeat is due */
    uint32_t slcan_refused;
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
    ot_can_node_init(&g.node);
    ot_stm32_serial_init();
    return OT_OK;
}

void ot_link_session(uint64_t session)
{
    g.codec.session = (uint32_t)session; /* the frames' CRCs carry its low 32 bits */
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
    ot_can_node_heartbeat(&g.node, &g.codec, &f);
    send_frames(&f, 1u);
}

/* A decoded message on its way to the protocol: 1 to deliver it. A fault trigger goes to the
 * board instead, which may refuse it (counted as a refused frame). */
static int note_message(const ot_msg_t *m)
{
    if (m->kind == OT_MSG_FAULT_TRIGGER) {
        if (!ot_stm32_fault_trigger(m->u.fault_trigger.kind)) {
            ot_can_codec_refuse(&g.codec, OT_CAN_REFUSED_BOARD);
        }
        return 0;
    }
    if (ot_can_node_note(&g.node, m)) {
        heartbeat();
    }
    return 1;
}

ot_err_t ot_link_receive(ot_msg_t *msg, uint32_t wait_us)
{
    (void)wait_us; /* called from the tick: whatever is buffered, no waiting */
    msg->kind = OT_MSG_NONE;
    if (ot_can_node_heartbeat_due(&g.node, (int64_t)ot_board_time_us())) {
        heartbeat(); /* the board's own clock: a heartbeat every 100 ms, idle or not */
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
                if (note_message(msg)) {
                    return OT_OK;
                }
                msg->kind = OT_MSG_NONE;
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
    const int then_heartbeat = ot_can_node_bridges(&g.node, cmd);
    send_frames(&f, 1u);
    if (then_heartbeat) {
        heartbeat();
    }
}

void ot_link_send_telemetry(const ot_msg_telemetry_t *t)
{
    ot_msg_telemetry_t tel = *t;
    const int then_heartbeat = ot_can_node_telemetry(&g.node, &tel, g.codec.refused + g.slcan_refused);
    ot_can_frame_t f[4];
    const unsigned n = ot_can_encode_telemetry(&g.codec, &tel, f);
    send_frames(f, n);
    if (then_heartbeat) {
        heartbeat();
    }
}

void ot_link_deinit(void)
{
    /* The port stays open: the MCU has nothing to release. */
}
