/* slcan_hub.c: omnitrack-slcan-hub, one SLCAN device shared by several clients as one CAN bus.
 *
 * A device that speaks SLCAN over one byte stream (an MCU's serial port, or QEMU's emulated
 * USART on a TCP socket) has room for one peer; the bench needs two on its bus, the plant and
 * the bench's own python-can node. The hub holds the device and serves clients on 127.0.0.1:
 * each frame line from a client goes to the device and to the other clients, each line from the
 * device to every client. SLCAN commands from a client (open, close, bit rate, version) are
 * answered here and not passed on: the device's bus is already open.
 *
 * usage: omnitrack-slcan-hub --device tcp:PORT | serial:PATH[@BAUD] --slcan-listen PORT
 *                            [-- COMMAND ARGS...]
 * With a COMMAND (QEMU, say), the hub starts it first, connects to its port (tcp:PORT on
 * 127.0.0.1, retried for 10 s) and ends it when it ends itself; it exits when the device closes.
 * Exit: 0 on SIGTERM or SIGINT, 1 when the device fails or closes, 2 for bad arguments. */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#define MAX_CLIENTS    8
#define LINE_MAX_BYTES 64  /* the longest SLCAN frame line is 27 bytes ("T" 8 id, 1 dlc, 16 data, CR) */
#define CONNECT_TRIES  200 /* 50 ms apart: 10 s */

typedef struct {
    int fd;
    char line[LINE_MAX_BYTES];
    size_t len;
    int overlong; /* the current line is past LINE_MAX_BYTES: it is dropped up to its end */
} peer_t;

static volatile sig_atomic_t g_stop;
static pid_t g_child = -1;
static peer_t g_device = { .fd = -1 };
static peer_t g_client[MAX_CLIENTS];
static unsigned long g_dropped; /* lines a client had no room for, or too long */

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static void usage(FILE *to)
{
    fputs("usage: omnitrack-slcan-hub --device tcp:PORT | serial:PATH[@BAUD] --slcan-listen PORT "
          "[-- COMMAND ARGS...]\n",
          to);
}

static int bad(const char *why)
{
    fprintf(stderr, "omnitrack-slcan-hub: %s\n", why);
    return 2;
}

static long number(const char *text, long lo, long hi)
{
    char *end = NULL;
    errno = 0;
    const long v = strtol(text, &end, 10);
    return ((errno != 0) || (end == text) || (*end != '\0') || (v < lo) || (v > hi)) ? -1 : v;
}

static void set_nonblocking(int fd)
{
    const int flags = fcntl(fd, F_GETFL, 0);
    if (flags >= 0) {
        (void)fcntl(fd, F_SETFL, flags | O_NONBLOCK);
    }
}

static int connect_tcp(int port)
{
    for (int k = 0; (k < CONNECT_TRIES) && !g_stop; k++) {
        const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (fd < 0) {
            return -1;
        }
        struct sockaddr_in a = { .sin_family = AF_INET, .sin_port = htons((uint16_t)port) };
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        if (connect(fd, (struct sockaddr *)&a, sizeof a) == 0) {
            const int one = 1;
            (void)setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
            return fd;
        }
        close(fd);
        if ((g_child > 0) && (waitpid(g_child, NULL, WNOHANG) == g_child)) {
            g_child = -1;
            return -1; /* the command ended before it listened */
        }
        const struct timespec pause = { 0, 50 * 1000 * 1000 };
        nanosleep(&pause, NULL);
    }
    return -1;
}

static speed_t baud_constant(long baud)
{
    switch (baud) {
    case 115200:
        return B115200;
    case 230400:
        return B230400;
    case 460800:
        return B460800;
    case 921600:
        return B921600;
    default:
        return 0;
    }
}

static int open_serial(const char *path, speed_t speed)
{
    const int fd = open(path, O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (fd < 0) {
        return -1;
    }
    struct termios t;
    if (tcgetattr(fd, &t) != 0) {
        close(fd);
        return -1;
    }
    cfmakeraw(&t);
    t.c_cflag |= CLOCAL | CREAD;
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    if ((cfsetispeed(&t, speed) != 0) || (cfsetospeed(&t, speed) != 0) || (tcsetattr(fd, TCSANOW, &t) != 0)) {
        close(fd);
        return -1;
    }
    return fd;
}

static int listen_on(int port)
{
    const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        return -1;
    }
    const int one = 1;
    (void)setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    struct sockaddr_in a = { .sin_family = AF_INET, .sin_port = htons((uint16_t)port) };
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK); /* loopback only */
    if ((bind(fd, (struct sockaddr *)&a, sizeof a) != 0) || (listen(fd, MAX_CLIENTS) != 0)) {
        close(fd);
        return -1;
    }
    set_nonblocking(fd);
    return fd;
}

/* All of a line or nothing: a client never sees half a frame. The device gets every byte (a
 * blocking write); a client with no room loses the line, counted. */
static void send_line(const peer_t *to, const char *line, size_t n)
{
    if (to == &g_device) {
        size_t done = 0;
        while (done < n) {
            const ssize_t w = write(to->fd, line + done, n - done);
            if (w > 0) {
                done += (size_t)w;
            } else if ((w < 0) && (errno == EINTR || errno == EAGAIN)) {
                struct pollfd p = { .fd = to->fd, .events = POLLOUT };
                (void)poll(&p, 1, 100);
            } else {
                return;
            }
        }
        return;
    }
    const ssize_t w = send(to->fd, line, n, MSG_NOSIGNAL | MSG_DONTWAIT);
    if ((w < 0) || ((size_t)w != n)) {
        g_dropped++; /* a partial send leaves the client to resynchronise at the next CR */
    }
}

static void answer_command(const peer_t *c, const char *line)
{
    switch (line[0]) {
    case 'V':
        send_line(c, "V1013\r", 6);
        break;
    case 'v':
        send_line(c, "vSTM32\r", 7);
        break;
    case 'N':
        send_line(c, "NHUB0\r", 6);
        break;
    case 'F':
        send_line(c, "F00\r", 4);
        break;
    default:
        send_line(c, "\r", 1); /* O, C, S, s, Z, M, m...: acknowledged, the device's bus is open */
        break;
    }
}

static int is_frame(const char *line)
{
    return (line[0] == 't') || (line[0] == 'T') || (line[0] == 'r') || (line[0] == 'R');
}

/* One complete line (its terminator included) from a peer. */
static void route(const peer_t *from, const char *line, size_t n)
{
    if (from == &g_device) {
        for (unsigned k = 0; k < MAX_CLIENTS; k++) {
            if (g_client[k].fd >= 0) {
                send_line(&g_client[k], line, n);
            }
        }
        return;
    }
    if (!is_frame(line)) {
        answer_command(from, line);
        return;
    }
    send_line(&g_device, line, n);
    for (unsigned k = 0; k < MAX_CLIENTS; k++) {
        if ((g_client[k].fd >= 0) && (&g_client[k] != from)) {
            send_line(&g_client[k], line, n);
        }
    }
}

/* Reads what a peer has; returns 0 when it has closed. */
static int drain(peer_t *p)
{
    char buf[4096];
    const ssize_t n = read(p->fd, buf, sizeof buf);
    if (n == 0) {
        return 0;
    }
    if (n < 0) {
        return (errno == EAGAIN) || (errno == EINTR);
    }
    for (ssize_t k = 0; k < n; k++) {
        const char ch = buf[k];
        if (p->len < LINE_MAX_BYTES) {
            p->line[p->len++] = ch;
        } else {
            p->overlong = 1;
        }
        if ((ch == '\r') || (ch == '\a')) {
            if (p->overlong) {
                g_dropped++;
            } else if (p->len > 1) {
                route(p, p->line, p->len); /* a bare CR or BEL is an acknowledgement: no one's */
            }
            p->len = 0;
            p->overlong = 0;
        }
    }
    return 1;
}

static void accept_client(int lfd)
{
    const int fd = accept4(lfd, NULL, NULL, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
        return;
    }
    for (unsigned k = 0; k < MAX_CLIENTS; k++) {
        if (g_client[k].fd < 0) {
            const int one = 1;
            (void)setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
            g_client[k] = (peer_t){ .fd = fd };
            return;
        }
    }
    close(fd); /* full */
}

static pid_t start_command(char **argv)
{
    const pid_t parent = getpid();
    const pid_t pid = fork();
    if (pid == 0) {
        /* The command goes with the hub, however the hub ends. */
        if ((prctl(PR_SET_PDEATHSIG, SIGTERM) != 0) || (getppid() != parent)) {
            _exit(127);
        }
        execvp(argv[0], argv);
        fprintf(stderr, "omnitrack-slcan-hub: cannot run %s: %s\n", argv[0], strerror(errno));
        _exit(127);
    }
    return pid;
}

static void end_command(void)
{
    if (g_child > 0) {
        (void)kill(g_child, SIGTERM);
        for (int k = 0; k < 100; k++) {
            if (waitpid(g_child, NULL, WNOHANG) == g_child) {
                g_child = -1;
                return;
            }
            const struct timespec pause = { 0, 20 * 1000 * 1000 };
            nanosleep(&pause, NULL);
        }
        (void)kill(g_child, SIGKILL);
        (void)waitpid(g_child, NULL, 0);
        g_child = -1;
    }
}

int main(int argc, char **argv)
{
    const char *device = NULL;
    long listen_port = -1;
    char **command = NULL;
    for (int k = 1; k < argc; k++) {
        if (strcmp(argv[k], "--") == 0) {
            if (k + 1 >= argc) {
                return bad("-- needs a command after it");
            }
            command = &argv[k + 1];
            break;
        }
        if ((strcmp(argv[k], "--device") == 0) && (k + 1 < argc)) {
            device = argv[++k];
        } else if ((strcmp(argv[k], "--slcan-listen") == 0) && (k + 1 < argc)) {
            listen_port = number(argv[++k], 1, 65535);
            if (listen_port < 0) {
                return bad("--slcan-listen: a TCP port 1..65535");
            }
        } else if ((strcmp(argv[k], "--help") == 0) || (strcmp(argv[k], "-h") == 0)) {
            usage(stdout);
            return 0;
        } else {
            usage(stderr);
            fprintf(stderr, "omnitrack-slcan-hub: unknown or incomplete option '%s'\n", argv[k]);
            return 2;
        }
    }
    if ((device == NULL) || (listen_port < 0)) {
        usage(stderr);
        return bad("--device and --slcan-listen are required");
    }
    long device_port = -1;
    const char *serial_path = NULL;
    speed_t speed = B460800;
    static char path_buf[256];
    if (strncmp(device, "tcp:", 4) == 0) {
        device_port = number(device + 4, 1, 65535);
        if (device_port < 0) {
            return bad("--device tcp:PORT: a TCP port 1..65535 on 127.0.0.1");
        }
    } else if (strncmp(device, "serial:", 7) == 0) {
        const char *at = strchr(device + 7, '@');
        const size_t n = (at != NULL) ? (size_t)(at - (device + 7)) : strlen(device + 7);
        if ((n == 0) || (n >= sizeof path_buf)) {
            return bad("--device serial:PATH[@BAUD]: a device path");
        }
        memcpy(path_buf, device + 7, n);
        path_buf[n] = '\0';
        serial_path = path_buf;
        if (at != NULL) {
            const long baud = number(at + 1, 1, 4000000);
            speed = baud_constant(baud);
            if (speed == 0) {
                return bad("--device serial:PATH@BAUD: BAUD is 115200, 230400, 460800 or 921600");
            }
        }
    } else {
        return bad("--device: tcp:PORT or serial:PATH[@BAUD]");
    }

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    if (prctl(PR_SET_PDEATHSIG, SIGTERM) != 0) {
        return bad("cannot tie the hub to its parent");
    }
    for (unsigned k = 0; k < MAX_CLIENTS; k++) {
        g_client[k].fd = -1;
    }
    if (command != NULL) {
        g_child = start_command(command);
        if (g_child < 0) {
            fprintf(stderr, "omnitrack-slcan-hub: cannot start %s: %s\n", command[0], strerror(errno));
            return 1;
        }
    }
    g_device.fd = (serial_path != NULL) ? open_serial(serial_path, speed) : connect_tcp((int)device_port);
    if (g_device.fd < 0) {
        if (serial_path != NULL) {
            fprintf(stderr, "omnitrack-slcan-hub: cannot open %s: %s\n", serial_path, strerror(errno));
        } else {
            fprintf(stderr, "omnitrack-slcan-hub: nothing listens on 127.0.0.1:%ld%s\n", device_port,
                    (command != NULL) ? " (the command did not open it)" : "");
        }
        end_command();
        return 1;
    }
    set_nonblocking(g_device.fd);
    const int lfd = listen_on((int)listen_port);
    if (lfd < 0) {
        fprintf(stderr, "omnitrack-slcan-hub: cannot listen on 127.0.0.1:%ld: %s\n", listen_port,
                strerror(errno));
        end_command();
        return 1;
    }
    int rc = 0;
    while (!g_stop) {
        struct pollfd p[2 + MAX_CLIENTS];
        p[0] = (struct pollfd){ .fd = g_device.fd, .events = POLLIN };
        p[1] = (struct pollfd){ .fd = lfd, .events = POLLIN };
        for (unsigned k = 0; k < MAX_CLIENTS; k++) {
            p[2 + k] = (struct pollfd){ .fd = g_client[k].fd, .events = POLLIN };
        }
        if (poll(p, 2 + MAX_CLIENTS, 200) < 0) {
            continue; /* EINTR: the loop looks at g_stop */
        }
        if ((p[0].revents & (POLLIN | POLLHUP | POLLERR)) != 0) {
            if (!drain(&g_device)) {
                fputs("omnitrack-slcan-hub: the device closed its end\n", stderr);
                rc = 1;
                break;
            }
        }
        if ((p[1].revents & POLLIN) != 0) {
            accept_client(lfd);
        }
        for (unsigned k = 0; k < MAX_CLIENTS; k++) {
            if ((g_client[k].fd >= 0) && ((p[2 + k].revents & (POLLIN | POLLHUP | POLLERR)) != 0)) {
                if (!drain(&g_client[k])) {
                    close(g_client[k].fd);
                    g_client[k].fd = -1;
                }
            }
        }
        if ((g_child > 0) && (waitpid(g_child, NULL, WNOHANG) == g_child)) {
            g_child = -1;
            fputs("omnitrack-slcan-hub: the command ended\n", stderr);
            rc = 1;
            break;
        }
    }
    end_command();
    if (g_dropped > 0) {
        fprintf(stderr, "omnitrack-slcan-hub: %lu lines dropped (a client without room, or too long)\n",
                g_dropped);
    }
    return rc;
}
