/* ot_link_stm32_can.c: ot_link.h for the STM32F405 image over two carriers of the same frames of
 * hil/msg/omnitrack.dbc, through the one portable codec: bxCAN1 at 1 Mbit/s (when the controller
 * answers: QEMU models none) and USART2 in SLCAN framing, where the MCU is the SLCAN device. What
 * the link sends goes out on each carrier that has delivered a frame of the bench for this node
 * that passed the codec's checks; until one has, on both. Runs in the control tick: it never
 * waits, whatever wait_us says. Formats: those of the DBC. */
#include "ot_link_stm32_can.h"

#include "ot_board.h"
#include "ot_board_stm32f405.h"
#include "ot_can_codec.h"
#include "ot_can_e2e.h"
#include "ot_can_node.h"
#include "ot_gains.h"
#include "ot_link.h"
#include "ot_slcan.h"

/* Bytes parsed and CAN frames taken per call at most, so a flood on either cannot hold the tick
 * (a frame line is 21 bytes; the CAN ring holds 31 frames). */
#define BYTES_PER_CALL      256u
#define CAN_FRAMES_PER_CALL 32u

/* The carriers (bits of present and in_use). */
#define CARRIER_CAN    (1u << 0) /* bxCAN1 */
#define CARRIER_SERIAL (1u << 1) /* USART2, SLCAN */

static struct {
    ot_link_stm32_can_options_t opt;
    ot_slcan_parser_t parser;
    ot_can_codec_t codec;
    ot_can_node_t node;     /* HEARTBEAT's state, the last status, when a heartbeat is due */
    uint8_t present;        /* CARRIER_* this board has */
    uint8_t in_use;         /* carriers that delivered a valid frame of the bench for this node */
    uint8_t can_first;      /* the carrier read first this call: they take turns */
    uint8_t fault_pending;  /* the fault record of the last reset, reported until a run begins */
    uint32_t fault_session; /* the session of the run the fault ended */
    uint32_t slcan_refused;
    uint32_t serial_dropped;  /* lines not sent: the transmit ring was full */
    ot_stm32_can_stats_t can; /* the controller's counts (its drops, bus-off), at the last tick */
} g;

/* The session of the run, kept over a reset as the fault record is (not zeroed at start-up): the
 * record a fault leaves is reported under the session of the run it ended, which the bench
 * checks it with. check tells a kept session from what the RAM held at power-up. */
static struct {
    uint32_t session, check;
} g_kept __attribute__((section(".noinit")));
#define KEPT_CHECK(s) ((s) ^ 0x5E55104Eu)

void ot_link_stm32_can_configure(const ot_link_stm32_can_options_t *opt)
{
    g.opt = *opt;
}

const char *ot_link_name(void)
{
    return "stm32-can";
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
    g.in_use = 0u;
    g.can_first = 0u;
    g.slcan_refused = 0u;
    g.serial_dropped = 0u;
    ot_stm32_serial_init();
    g.present = CARRIER_SERIAL;
    /* The hardware filters pass exactly this node's frames from the bench. */
    uint16_t ids[OT_CAN_RECEIVE_IDS_MAX];
    const unsigned n = ot_can_codec_receive_ids(&g.codec, ids, OT_CAN_RECEIVE_IDS_MAX);
    if (ot_stm32_can_init(ids, n)) {
        g.present |= CARRIER_CAN;
    }
    ot_stm32_can_poll(&g.can);
    g.fault_pending = (ot_stm32_last_fault.magic == OT_STM32_FAULT_MAGIC) ? 1u : 0u;
    g.fault_session = (g_kept.check == KEPT_CHECK(g_kept.session)) ? g_kept.session : g.opt.session;
    return OT_OK;
}

void ot_link_session(uint64_t session)
{
    g.codec.session = (uint32_t)session; /* the frames' CRCs carry its low 32 bits */
    g_kept.session = (uint32_t)session;
    g_kept.check = KEPT_CHECK((uint32_t)session);
    /* What was refused before the run had its session (the plant's first samples, sealed under
     * a session this board did not know yet) is not the run's: its first step starts clean. */
    g.node.refused_reported = g.codec.refused + g.slcan_refused;
}

/* The carriers what is sent goes out on: those in use, or every one this board has. */
static uint8_t out_carriers(void)
{
    return (g.in_use != 0u) ? g.in_use : g.present;
}

static void write_text(const char *text, size_t n)
{
    if (ot_stm32_serial_write(text, n) != n) {
        g.serial_dropped++; /* all or nothing: a line is never cut */
    }
}

/* One codec frame to bxCAN's queue (nothing where the controller is absent). */
static void write_can(const ot_can_frame_t *f)
{
    ot_stm32_can_frame_t out = { .id = f->id, .len = f->len, .data = { 0 } };
    for (unsigned b = 0; (b < f->len) && (b < 8u); b++) {
        out.data[b] = f->data[b];
    }
    (void)ot_stm32_can_write(&out);
}

static void send_frames(const ot_can_frame_t *f, unsigned n)
{
    const uint8_t to = out_carriers();
    if ((to & CARRIER_CAN) != 0u) {
        for (unsigned k = 0; k < n; k++) {
            write_can(&f[k]); /* a frame the mailboxes cannot take is counted there */
        }
    }
    if ((to & CARRIER_SERIAL) != 0u) {
        /* one step's telemetry is the longest batch */
        char text[OT_CAN_TELEMETRY_FRAMES_MAX * OT_SLCAN_FRAME_TEXT_MAX];
        size_t len = 0u;
        for (unsigned k = 0; (k < n) && (k < OT_CAN_TELEMETRY_FRAMES_MAX); k++) {
            len += ot_slcan_format(&f[k], text + len, sizeof text - len);
        }
        if (len > 0u) {
            write_text(text, len);
        }
    }
}

static void heartbeat(void)
{
    ot_can_frame_t f[2];
    unsigned n = 0;
    ot_can_node_heartbeat(&g.node, &g.codec, &f[n++]);
    if (g.fault_pending) {
        /* The last reset followed a fault: its record goes with every heartbeat until a run's
         * configuration arrives, so a bench that joins after the reset still hears it. */
        const ot_stm32_fault_t *r = &ot_stm32_last_fault;
        if (ot_can_encode_fault_record(&g.codec, r->kind, r->cfsr, r->hfsr & OT_STM32_HFSR_FORCED, &f[n])) {
            ot_can_e2e_seal_session(&f[n], g.fault_session);
            n++;
        }
    }
    send_frames(f, n);
}

void ot_stm32_fault_report(const ot_stm32_fault_t *record)
{
    /* The bridges as they now are, off (every switch open), as a command that answers no
     * sample, then the record: on every carrier this board has, the serial one polled. */
    ot_msg_bridges_t off = { 0 };
    off.seq = OT_ACTUATORS_UNSOLICITED_SEQ;
    off.status = OT_STATUS_DISARMED;
    ot_can_frame_t f[2];
    ot_can_encode_bridges(&g.codec, &off, ot_board_pwm_period(), &f[0]);
    unsigned n = 1u;
    if (ot_can_encode_fault_record(&g.codec, record->kind, record->cfsr, record->hfsr & OT_STM32_HFSR_FORCED,
                                   &f[1])) {
        n = 2u;
    }
    char text[2u * OT_SLCAN_FRAME_TEXT_MAX];
    size_t len = 0u;
    for (unsigned k = 0; k < n; k++) {
        len += ot_slcan_format(&f[k], text + len, sizeof text - len);
        write_can(&f[k]); /* absent or full: nothing, and nothing waits */
    }
    ot_stm32_serial_write_polled(text, len);
}

/* A decoded message on its way to the protocol: 1 to deliver it. A fault trigger goes to the
 * board instead, which refuses it unless it is the processor-in-the-loop one (counted as a
 * refused frame). */
static int note_message(const ot_msg_t *m)
{
    if (m->kind == OT_MSG_FAULT_TRIGGER) {
        if (!ot_stm32_fault_trigger(m->u.fault_trigger.kind)) {
            ot_can_codec_refuse(&g.codec, OT_CAN_REFUSED_BOARD);
        }
        return 0;
    }
    if ((m->kind == OT_MSG_CONFIG) && g.fault_pending) {
        g.fault_pending = 0u;
        ot_stm32_last_fault.magic = 0u; /* reported: the next reset is not taken for another */
    }
    if (ot_can_node_note(&g.node, m)) {
        heartbeat();
    }
    return 1;
}

/* One frame from a carrier: 1 with *msg when it completes a message to deliver. A frame of this
 * node that the codec did not refuse puts its carrier in use. */
static int take_frame(const ot_can_frame_t *f, uint8_t carrier, ot_msg_t *msg)
{
    const uint32_t refused = g.codec.refused;
    const int done = ot_can_decode(&g.codec, f, msg);
    if ((ot_can_node_of(f->id) == g.codec.node) && (g.codec.refused == refused)) {
        g.in_use |= carrier;
    }
    if (done && note_message(msg)) {
        return 1;
    }
    msg->kind = OT_MSG_NONE;
    return 0;
}

static int receive_can(ot_msg_t *msg)
{
    ot_stm32_can_frame_t in;
    for (unsigned n = 0; (n < CAN_FRAMES_PER_CALL) && ot_stm32_can_read(&in); n++) {
        /* A DLC above 8 is no classic frame's length: the codec refuses it as one. */
        ot_can_frame_t f = { .id = in.id, .len = (in.len > 8u) ? 9u : in.len, .data = { 0 } };
        for (unsigned b = 0; b < 8u; b++) {
            f.data[b] = in.data[b];
        }
        if (take_frame(&f, CARRIER_CAN, msg)) {
            return 1;
        }
    }
    return 0;
}

static int receive_serial(ot_msg_t *msg)
{
    for (unsigned n = 0; n < BYTES_PER_CALL; n++) {
        const int c = ot_stm32_serial_getc();
        if (c < 0) {
            break;
        }
        ot_can_frame_t f;
        switch (ot_slcan_feed(&g.parser, (uint8_t)c, &f)) {
        case OT_SLCAN_FRAME:
            if (take_frame(&f, CARRIER_SERIAL, msg)) {
                return 1;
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
    return 0;
}

ot_err_t ot_link_receive(ot_msg_t *msg, uint32_t wait_us)
{
    (void)wait_us; /* called from the tick: whatever is buffered, no waiting */
    msg->kind = OT_MSG_NONE;
    ot_stm32_can_poll(&g.can);
    if (ot_can_node_heartbeat_due(&g.node, (int64_t)ot_board_time_us())) {
        heartbeat(); /* the board's own clock: a heartbeat every 100 ms, idle or not */
    }
    g.can_first = (uint8_t)!g.can_first;
    if (g.can_first) {
        (void)(receive_can(msg) || receive_serial(msg));
    } else {
        (void)(receive_serial(msg) || receive_can(msg));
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

void ot_link_send_facts(const ot_msg_facts_t *f)
{
    ot_can_frame_t out[OT_CAN_FACTS_FRAMES];
    const unsigned n = ot_can_encode_facts(&g.codec, f, out);
    send_frames(out, n);
}

void ot_link_send_telemetry(const ot_msg_telemetry_t *t)
{
    ot_msg_telemetry_t tel = *t;
    const int then_heartbeat = ot_can_node_telemetry(&g.node, &tel, g.codec.refused + g.slcan_refused);
    ot_can_frame_t f[OT_CAN_TELEMETRY_FRAMES_MAX];
    const unsigned n = ot_can_encode_telemetry(&g.codec, &tel, f);
    send_frames(f, n);
    if (then_heartbeat) {
        heartbeat();
    }
}

void ot_link_deinit(void)
{
    /* The carriers stay open: the MCU has nothing to release. */
}
