/* pingpong.c: omnitrack-pingpong, the bounds of a lock-step step on this machine. It times round
 * trips between two processes, first as bare UDP datagrams on 127.0.0.1, then as LCM messages on
 * the given URL, so that `make bench-hil` sets the bench's factor beside what the bus allows.
 * usage: omnitrack-pingpong --lcm-url URL [--round-trips N] [--cpu C] */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <lcm/lcm.h>

enum { PAYLOAD = 100, WARMUP = 200 };

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int bound_socket(struct sockaddr_in *at)
{
    const int fd = socket(AF_INET, SOCK_DGRAM, 0);
    memset(at, 0, sizeof *at);
    at->sin_family = AF_INET;
    at->sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof *at;
    if ((fd < 0) || (bind(fd, (struct sockaddr *)at, sizeof *at) != 0)
        || (getsockname(fd, (struct sockaddr *)at, &len) != 0)) {
        return -1;
    }
    return fd;
}

/* Seconds per round trip of one datagram each way; < 0 when a socket fails. */
static double udp_round_trip(long n)
{
    struct sockaddr_in a, b;
    const int fa = bound_socket(&a), fb = bound_socket(&b);
    if ((fa < 0) || (fb < 0)) {
        return -1.0;
    }
    char buf[PAYLOAD] = { 0 };
    const pid_t child = fork();
    if (child == 0) {
        for (;;) {
            if ((recv(fb, buf, sizeof buf, 0) < 0)
                || (sendto(fb, buf, sizeof buf, 0, (struct sockaddr *)&a, sizeof a) < 0)) {
                _exit(1);
            }
        }
    }
    double t0 = 0.0;
    for (long i = 0; i < n + WARMUP; i++) {
        if (i == WARMUP) {
            t0 = now_s();
        }
        if ((sendto(fa, buf, sizeof buf, 0, (struct sockaddr *)&b, sizeof b) < 0)
            || (recv(fa, buf, sizeof buf, 0) < 0)) {
            t0 = -1.0;
            break;
        }
    }
    const double t = (t0 < 0.0) ? -1.0 : (now_s() - t0) / (double)n;
    kill(child, SIGKILL);
    waitpid(child, NULL, 0);
    close(fa);
    close(fb);
    return t;
}

static lcm_t *g_lcm;
static int g_heard;

static void on_ping(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)channel;
    (void)user;
    lcm_publish(g_lcm, "OTPINGPONG_PONG", rbuf->data, rbuf->data_size);
}

static void on_pong(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)rbuf;
    (void)channel;
    (void)user;
    g_heard = 1;
}

/* Seconds per round trip of one LCM message each way, through LCM's receive path. */
static double lcm_round_trip(const char *url, long n)
{
    const pid_t child = fork();
    if (child == 0) {
        g_lcm = lcm_create(url);
        if (g_lcm == NULL) {
            _exit(1);
        }
        lcm_subscribe(g_lcm, "OTPINGPONG_PING", on_ping, NULL);
        for (;;) {
            if (lcm_handle(g_lcm) != 0) {
                _exit(1);
            }
        }
    }
    lcm_t *lcm = lcm_create(url);
    double t = -1.0;
    if (lcm != NULL) {
        lcm_subscribe(lcm, "OTPINGPONG_PONG", on_pong, NULL);
        uint8_t buf[PAYLOAD] = { 0 };
        /* until the peer answers (its subscription may not be up yet), for up to 5 s */
        for (int tries = 0; (tries < 500) && !g_heard; tries++) {
            lcm_publish(lcm, "OTPINGPONG_PING", buf, sizeof buf);
            (void)lcm_handle_timeout(lcm, 10);
        }
        double t0 = 0.0;
        long answered = 0;
        while (g_heard && (answered < n + WARMUP)) {
            if (answered == WARMUP) {
                t0 = now_s();
            }
            g_heard = 0;
            lcm_publish(lcm, "OTPINGPONG_PING", buf, sizeof buf);
            while (!g_heard && (lcm_handle_timeout(lcm, 1000) > 0)) {}
            answered += g_heard;
        }
        if (answered == n + WARMUP) {
            t = (now_s() - t0) / (double)n;
        }
        lcm_destroy(lcm);
    }
    kill(child, SIGKILL);
    waitpid(child, NULL, 0);
    return t;
}

int main(int argc, char **argv)
{
    const char *url = NULL;
    long n = 20000;
    int cpu = -1;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--lcm-url") == 0) {
            url = argv[i + 1];
        } else if (strcmp(argv[i], "--round-trips") == 0) {
            n = strtol(argv[i + 1], NULL, 10);
        } else if (strcmp(argv[i], "--cpu") == 0) {
            cpu = (int)strtol(argv[i + 1], NULL, 10);
        } else {
            fprintf(stderr, "error: unknown argument '%s'\n", argv[i]);
            return 2;
        }
    }
    if ((url == NULL) || (n < 1) || (n > 10000000) || (cpu < -1) || (cpu >= CPU_SETSIZE)
        || ((argc % 2) == 0)) {
        fprintf(stderr, "usage: omnitrack-pingpong --lcm-url URL [--round-trips 1..10000000] [--cpu C]\n");
        return 2;
    }
    if (cpu >= 0) {
        /* the two processes on one core, as the bench runs a plant and its firmware */
        cpu_set_t one;
        CPU_ZERO(&one);
        CPU_SET(cpu, &one);
        if (sched_setaffinity(0, sizeof one, &one) != 0) {
            fprintf(stderr, "error: cannot run on CPU %d\n", cpu);
            return 2;
        }
    }
    const double udp = udp_round_trip(n);
    const double via_lcm = lcm_round_trip(url, n);
    if ((udp < 0.0) || (via_lcm < 0.0)) {
        fprintf(stderr, "error: a round trip failed (%s)\n", udp < 0.0 ? "UDP on 127.0.0.1" : url);
        return 1;
    }
    printf("{\"round_trips\": %ld, \"udp_round_trip_s\": %.9f, \"lcm_round_trip_s\": %.9f}\n", n, udp,
           via_lcm);
    return 0;
}
