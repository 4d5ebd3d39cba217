/* ot_link_can.c: ot_link.h over CAN for a process on the bench PC. Two transports: SLCAN lines on
 * TCP connections to 127.0.0.1 (the firmware is the SLCAN device; every connection is a node of
 * one bus, so what one client sends the others see too), or a raw SocketCAN socket. The frames
 * themselves are the portable codec's (firmware/can). */
#define _DEFAULT_SOURCE
#include "ot_link_can.h"

#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>

#include "ot_board.h"
#include "ot_can_codec.h"
#include "ot_can_node.h"
#include "ot_gains.h"
#include "ot_link.h"
#include "ot_slcan.h"

#define MAX_CLIENTS 4
#define RX_BUF      4096

typedef struct {
    int fd;
    ot_slcan_parser_t parser;
    uint8_t buf[RX_BUF];
    size_t head, tail;
} client_t;

static struct {
    ot_link_can_options_t opt;
    int listen_fd;
    int can_fd;
    client_t client[MAX_CLIENTS];
    ot_can_codec_t codec;
    ot_can_node_t node;              /* HEARTBEAT's state, the last status, when a heartbeat is due */
    uint64_t last_idle_heartbeat_us; /* the host's monotonic time */
    uint64_t frames_in, frames_out, tx_dropped;
    uint32_t slcan_refused;
} g = { .listen_fd = -1, .can_fd = -1 };

void ot_link_can_configure(const ot_link_can_options_t *opt)
{
    g.opt = *opt;
}

const char *ot_link_name(void)
{
    return "can";
}

static void set_nonblocking(int fd)
{
    const int flags = fcntl(fd, F_GETFL, 0);
    if (flags >= 0) {
        (void)fcntl(fd, F_SETFL, flags | O_NONBLOCK);
    }
}

static ot_err_t open_slcan(void)
{
    g.listen_fd = socket(AF_INET, SOCK_STREAM, 0);
    if (g.listen_fd < 0) {
        return OT_ERR_STATE;
    }
    const int one = 1;
    (void)setsockopt(g.listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    struct sockaddr_in addr;
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK); /* never reachable from another machine */
    addr.sin_port = htons(g.opt.slcan_port);
    if ((bind(g.listen_fd, (struct sockaddr *)&addr, sizeof addr) != 0)
        || (listen(g.listen_fd, MAX_CLIENTS) != 0)) {
        fprintf(stderr, "error: cannot serve SLCAN on 127.0.0.1:%u: %s\n", g.opt.slcan_port, strerror(errno));
        return OT_ERR_STATE;
    }
    socklen_t len = sizeof addr;
    if ((getsockname(g.listen_fd, (struct sockaddr *)&addr, &len) == 0) && (g.opt.announce_fd >= 0)) {
        char line[64];
        const int n = snprintf(line, sizeof line, "listening 127.0.0.1:%u\n", ntohs(addr.sin_port));
        if ((n > 0) && (write(g.opt.announce_fd, line, (size_t)n) != n)) {
            return OT_ERR_STATE;
        }
    }
    return OT_OK;
}

static ot_err_t open_socketcan(void)
{
    g.can_fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (g.can_fd < 0) {
        fprintf(stderr, "error: no SocketCAN here: %s\n", strerror(errno));
        return OT_ERR_STATE;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    (void)snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", g.opt.socketcan);
    if (ioctl(g.can_fd, SIOCGIFINDEX, &ifr) != 0) {
        fprintf(stderr, "error: no CAN interface '%s': %s\n", g.opt.socketcan, strerror(errno));
        return OT_ERR_STATE;
    }
    /* The kernel passes only this node's standard frames. */
    struct can_filter filter = { .can_id = (canid_t)g.opt.node << OT_CAN_NODE_SHIFT,
                                 .can_mask =
                                     CAN_EFF_FLAG | CAN_RTR_FLAG | (OT_CAN_ID_MAX & ~OT_CAN_CMD_MASK) };
    (void)setsockopt(g.can_fd, SOL_CAN_RAW, CAN_RAW_FILTER, &filter, sizeof filter);
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(g.can_fd, (struct sockaddr *)&addr, sizeof addr) != 0) {
        fprintf(stderr, "error: cannot bind to '%s': %s\n", g.opt.socketcan, strerror(errno));
        return OT_ERR_STATE;
    }
    return OT_OK;
}

ot_err_t ot_link_init(void)
{
    for (int i = 0; i < MAX_CLIENTS; i++) {
        g.client[i].fd = -1;
    }
    if (g.opt.node > OT_CAN_NODE_MAX) {
        return OT_ERR_ARG;
    }
    ot_can_codec_init(&g.codec, g.opt.node, g.opt.telemetry_every, ot_gains_compiled.control_period_us);
    g.codec.session = g.opt.session;
    ot_can_node_init(&g.node);
    return (g.opt.socketcan != NULL) ? open_socketcan() : open_slcan();
}

void ot_link_session(uint64_t session)
{
    g.codec.session = (uint32_t)session; /* the frames' CRCs carry its low 32 bits */
}

static void drop_client(client_t *c)
{
    if (c->fd >= 0) {
        (void)close(c->fd);
        c->fd = -1;
    }
}

static void accept_client(void)
{
    const int fd = accept(g.listen_fd, NULL, NULL);
    if (fd < 0) {
        return;
    }
    for (int i = 0; i < MAX_CLIENTS; i++) {
        if (g.client[i].fd < 0) {
            client_t *c = &g.client[i];
            const int one = 1;
            (void)setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
            set_nonblocking(fd);
            c->fd = fd;
            c->head = c->tail = 0;
            ot_slcan_init(&c->parser);
            return;
        }
    }
    (void)close(fd); /* the bus is full */
}

/* Writes all of text to one client, or drops it: a client that does not read must not stall the law. */
static void write_client(client_t *c, const char *text, size_t n)
{
    if (c->fd < 0) {
        return;
    }
    const ssize_t w = send(c->fd, text, n, MSG_NOSIGNAL);
    if (w != (ssize_t)n) {
        g.tx_dropped++;
        if ((w < 0) && (errno != EAGAIN) && (errno != EWOULDBLOCK)) {
            drop_client(c);
        }
    }
}

static void send_frames(const ot_can_frame_t *f, unsigned n, const client_t *except)
{
    if (g.can_fd >= 0) {
        for (unsigned k = 0; k < n; k++) {
            struct can_frame cf;
            memset(&cf, 0, sizeof cf);
            cf.can_id = f[k].id;
            cf.can_dlc = f[k].len;
            memcpy(cf.data, f[k].data, f[k].len);
            if (write(g.can_fd, &cf, sizeof cf) != (ssize_t)sizeof cf) {
                g.tx_dropped++;
            }
        }
        g.frames_out += n;
        return;
    }
    /* one step's telemetry is the longest batch */
    char text[OT_CAN_TELEMETRY_FRAMES_MAX * OT_SLCAN_FRAME_TEXT_MAX];
    size_t len = 0;
    for (unsigned k = 0; (k < n) && (k < OT_CAN_TELEMETRY_FRAMES_MAX); k++) {
        len += ot_slcan_format(&f[k], text + len, sizeof text - len);
    }
    for (int i = 0; i < MAX_CLIENTS; i++) {
        if ((g.client[i].fd >= 0) && (&g.client[i] != except)) {
            write_client(&g.client[i], text, len);
        }
    }
    g.frames_out += n;
}

static uint64_t host_us_now(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        return 0u;
    }
    return ((uint64_t)ts.tv_sec * 1000000u) + ((uint64_t)ts.tv_nsec / 1000u);
}

static void heartbeat(void)
{
    ot_can_frame_t f;
    ot_can_node_heartbeat(&g.node, &g.codec, &f);
    send_frames(&f, 1u, NULL);
}

/* A decoded message on its way to the protocol: 1 to deliver it. The bench's clock is the
 * samples' here, so a sample's time decides when a heartbeat is due. A fault trigger is not for
 * this board: refused and counted, and *m is then no message. */
static int note_message(ot_msg_t *m)
{
    if (m->kind == OT_MSG_FAULT_TRIGGER) {
        ot_can_codec_refuse(&g.codec, OT_CAN_REFUSED_BOARD);
        m->kind = OT_MSG_NONE;
        return 0;
    }
    const int now = ot_can_node_note(&g.node, m);
    if ((m->kind == OT_MSG_SAMPLE) && ot_can_node_heartbeat_due(&g.node, m->u.sample.utime_us)) {
        heartbeat();
    }
    if (now) {
        heartbeat();
    }
    return 1;
}

/* Parses what one client has buffered; 1 with *msg as soon as a frame completes a message. */
static int drain_client(client_t *c, ot_msg_t *msg)
{
    while (c->head < c->tail) {
        ot_can_frame_t f;
        const ot_slcan_event_t ev = ot_slcan_feed(&c->parser, c->buf[c->head++], &f);
        switch (ev) {
        case OT_SLCAN_FRAME:
            g.frames_in++;
            { /* one bus: the other clients hear what this one sent */
                char text[OT_SLCAN_FRAME_TEXT_MAX];
                const size_t n = ot_slcan_format(&f, text, sizeof text);
                for (int i = 0; i < MAX_CLIENTS; i++) {
                    if ((g.client[i].fd >= 0) && (&g.client[i] != c)) {
                        write_client(&g.client[i], text, n);
                    }
                }
            }
            if (ot_can_decode(&g.codec, &f, msg) && note_message(msg)) {
                return 1;
            }
            break;
        case OT_SLCAN_VERSION:
            write_client(c, "V1013\r", 6u);
            break;
        case OT_SLCAN_SERIAL:
            write_client(c, "NOT01\r", 6u);
            break;
        case OT_SLCAN_OPEN:
        case OT_SLCAN_CLOSE:
        case OT_SLCAN_SETUP:
        case OT_SLCAN_OK_OTHER:
            write_client(c, "\r", 1u);
            break;
        case OT_SLCAN_REFUSED:
            g.slcan_refused++;
            write_client(c, "\a", 1u);
            break;
        case OT_SLCAN_EMPTY:
        case OT_SLCAN_NONE:
        default:
            break;
        }
    }
    c->head = c->tail = 0;
    return 0;
}

static int read_socketcan(ot_msg_t *msg)
{
    struct can_frame cf;
    const ssize_t n = read(g.can_fd, &cf, sizeof cf);
    if (n != (ssize_t)sizeof cf) {
        return -1;
    }
    g.frames_in++;
    if ((cf.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0u) {
        return 0;
    }
    ot_can_frame_t f = { .id = (uint16_t)(cf.can_id & CAN_SFF_MASK), .len = cf.can_dlc, .data = { 0 } };
    if (f.len > 8u) {
        f.len = 9u; /* refused by the codec as a wrong length */
    } else {
        memcpy(f.data, cf.data, f.len);
    }
    if (ot_can_decode(&g.codec, &f, msg) && note_message(msg)) {
        return 1;
    }
    return 0;
}

ot_err_t ot_link_receive(ot_msg_t *msg, uint32_t wait_us)
{
    for (int i = 0; i < MAX_CLIENTS; i++) {
        if ((g.client[i].fd >= 0) && drain_client(&g.client[i], msg)) {
            return OT_OK;
        }
    }
    struct pollfd pfd[MAX_CLIENTS + 1];
    int n = 0;
    pfd[n++] =
        (struct pollfd){ .fd = (g.can_fd >= 0) ? g.can_fd : g.listen_fd, .events = POLLIN, .revents = 0 };
    for (int i = 0; i < MAX_CLIENTS; i++) {
        pfd[n++] = (struct pollfd){ .fd = g.client[i].fd, .events = POLLIN, .revents = 0 };
    }
    /* The posix board's clock moves only with the plant's frames (samples and clock ticks),
     * so no timeout falls due between them: wait up to a heartbeat period of the host's time,
     * after which the idle link says it is alive. */
    (void)wait_us;
    const int ready = poll(pfd, (nfds_t)n, OT_CAN_HEARTBEAT_US / 1000);
    if (ready < 0) {
        if (errno == EINTR) {
            msg->kind = OT_MSG_NONE;
            return OT_OK;
        }
        fprintf(stderr, "error: CAN receive failed: %s\n", strerror(errno));
        return OT_ERR_STATE;
    }
    msg->kind = OT_MSG_NONE;
    if (ready == 0) {
        /* Idle, the link still says it is alive: a heartbeat every OT_CAN_HEARTBEAT_US of the host's
         * time (the board's clock stands still while no sample comes). */
        const uint64_t now = host_us_now();
        if (now - g.last_idle_heartbeat_us >= (uint64_t)OT_CAN_HEARTBEAT_US) {
            g.last_idle_heartbeat_us = now;
            heartbeat();
        }
        return OT_OK;
    }
    if ((pfd[0].revents & POLLIN) != 0) {
        if (g.can_fd >= 0) {
            const int r = read_socketcan(msg);
            if (r < 0) {
                fprintf(stderr, "error: CAN receive failed: %s\n", strerror(errno));
                return OT_ERR_STATE;
            }
            if (r > 0) {
                return OT_OK;
            }
        } else {
            accept_client();
        }
    }
    for (int i = 0; i < MAX_CLIENTS; i++) {
        client_t *c = &g.client[i];
        if ((c->fd < 0) || ((pfd[i + 1].revents & (POLLIN | POLLHUP | POLLERR)) == 0)) {
            continue;
        }
        const ssize_t got = recv(c->fd, c->buf, sizeof c->buf, 0);
        if (got <= 0) {
            if ((got == 0) || ((errno != EAGAIN) && (errno != EINTR))) {
                drop_client(c);
            }
            continue;
        }
        c->head = 0;
        c->tail = (size_t)got;
        if (drain_client(c, msg)) {
            return OT_OK;
        }
    }
    return OT_OK;
}

void ot_link_send_bridges(const ot_msg_bridges_t *cmd)
{
    ot_can_frame_t f;
    ot_can_encode_bridges(&g.codec, cmd, ot_board_pwm_period(), &f);
    const int then_heartbeat = ot_can_node_bridges(&g.node, cmd);
    send_frames(&f, 1u, NULL);
    if (then_heartbeat) {
        heartbeat();
    }
}

void ot_link_send_facts(const ot_msg_facts_t *f)
{
    ot_can_frame_t out[OT_CAN_FACTS_FRAMES];
    const unsigned n = ot_can_encode_facts(&g.codec, f, out);
    send_frames(out, n, NULL);
}

void ot_link_send_telemetry(const ot_msg_telemetry_t *t)
{
    ot_msg_telemetry_t tel = *t;
    const int then_heartbeat = ot_can_node_telemetry(&g.node, &tel, g.codec.refused + g.slcan_refused);
    ot_can_frame_t f[OT_CAN_TELEMETRY_FRAMES_MAX];
    const unsigned n = ot_can_encode_telemetry(&g.codec, &tel, f);
    send_frames(f, n, NULL);
    if (then_heartbeat) {
        heartbeat();
    }
}

void ot_link_deinit(void)
{
    for (int i = 0; i < MAX_CLIENTS; i++) {
        drop_client(&g.client[i]);
    }
    if (g.listen_fd >= 0) {
        (void)close(g.listen_fd);
        g.listen_fd = -1;
    }
    if (g.can_fd >= 0) {
        (void)close(g.can_fd);
        g.can_fd = -1;
    }
}

void ot_link_can_report(void)
{
    fprintf(stderr,
            "can: %llu frames in, %llu out, %llu dropped on send; refused: %u SLCAN lines, %u frames "
            "(length %u, identifier %u, crc %u, counter %u, range %u), %u fault triggers refused by the "
            "board\n",
            (unsigned long long)g.frames_in, (unsigned long long)g.frames_out,
            (unsigned long long)g.tx_dropped, g.slcan_refused, g.codec.refused,
            g.codec.refused_by[OT_CAN_REFUSED_LENGTH], g.codec.refused_by[OT_CAN_REFUSED_ID],
            g.codec.refused_by[OT_CAN_REFUSED_CRC], g.codec.refused_by[OT_CAN_REFUSED_COUNTER],
            g.codec.refused_by[OT_CAN_REFUSED_RANGE], g.codec.refused_by[OT_CAN_REFUSED_BOARD]);
}
