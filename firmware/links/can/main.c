/* main.c: omnitrack-fw-can, the firmware on the posix board over the CAN link, as a bench process.
 * usage: omnitrack-fw-can (--slcan-listen PORT | --socketcan IFACE) [--node N] [--telemetry-every N] */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "ot_link_can.h"
#include "ot_board_posix.h"
#include "ot_loop.h"
#include "ot_run_options.h"

static ot_loop_t g_loop;

static void usage(FILE *to)
{
    fprintf(to,
            "usage: omnitrack-fw-can (--slcan-listen PORT | --socketcan IFACE) [--node N] [--telemetry-every "
            "N]\n%s"
            "Runs the firmware against the bench over CAN (hil/msg/omnitrack.dbc): as an SLCAN device on\n"
            "127.0.0.1:PORT (0: any free port, announced on stdout as 'listening 127.0.0.1:PORT'), or on a\n"
            "SocketCAN interface. Node 1 and slow telemetry every 10 steps unless told. Exits 0 on STOP.\n",
            ot_run_options_usage);
}

/* A whole decimal number in [lo, hi], or -1. */
static long number(const char *text, long lo, long hi)
{
    char *end = NULL;
    const long v = strtol(text, &end, 10);
    return ((*text != '\0') && (*end == '\0') && (v >= lo) && (v <= hi)) ? v : -1;
}

int main(int argc, char **argv)
{
    ot_board_posix_die_with_parent();
    ot_link_can_options_t opt = {
        .slcan_port = 0, .socketcan = NULL, .node = 1, .telemetry_every = 10, .announce_fd = STDOUT_FILENO
    };
    int have_transport = 0;
    (void)ot_run_options_begin(&g_loop); /* failing gains are reported by the loop */
    for (int i = 1; i < argc; i++) {
        if ((strcmp(argv[i], "-h") == 0) || (strcmp(argv[i], "--help") == 0)) {
            usage(stdout);
            return 0;
        }
        if (i + 1 >= argc) {
            fprintf(stderr, "error: '%s' needs a value\n", argv[i]);
            return 2;
        }
        const char *flag = argv[i];
        const char *value = argv[++i];
        long v;
        const int shared = ot_run_option(&g_loop, flag, value);
        if (shared < 0) {
            return 2;
        }
        if (shared > 0) {
            continue;
        }
        if (strcmp(flag, "--slcan-listen") == 0) {
            if ((v = number(value, 0, 65535)) < 0) {
                fprintf(stderr, "error: --slcan-listen: a port 0..65535, got '%s'\n", value);
                return 2;
            }
            opt.slcan_port = (uint16_t)v;
            have_transport++;
        } else if (strcmp(flag, "--socketcan") == 0) {
            if ((strlen(value) == 0u) || (strlen(value) >= 16u)) {
                fprintf(stderr, "error: --socketcan: an interface name of 1..15 characters\n");
                return 2;
            }
            opt.socketcan = value;
            have_transport++;
        } else if (strcmp(flag, "--node") == 0) {
            if ((v = number(value, 0, 63)) < 0) {
                fprintf(stderr, "error: --node: a node id 0..63, got '%s'\n", value);
                return 2;
            }
            opt.node = (uint8_t)v;
        } else if (strcmp(flag, "--telemetry-every") == 0) {
            if ((v = number(value, 0, 65535)) < 0) {
                fprintf(stderr, "error: --telemetry-every: steps 0..65535, got '%s'\n", value);
                return 2;
            }
            opt.telemetry_every = (uint16_t)v;
        } else {
            fprintf(stderr, "error: unknown argument '%s'\n", flag);
            usage(stderr);
            return 2;
        }
    }
    if (have_transport != 1) {
        fprintf(stderr, "error: give exactly one of --slcan-listen and --socketcan\n");
        usage(stderr);
        return 2;
    }
    if (ot_run_options_session(&g_loop) < 0) {
        return 2;
    }
    if (g_loop.session_given) {
        /* CAN carries the low 32 bits, in the CRCs: those are the session the protocol sees. */
        g_loop.session &= 0xFFFFFFFFu;
        opt.session = (uint32_t)g_loop.session;
    }
    setvbuf(stdout, NULL, _IOLBF, 0);
    ot_link_can_configure(&opt);
    const int rc = ot_loop_lockstep(&g_loop);
    if (rc != 0) {
        ot_board_posix_report_failure((int)g_loop.failed);
    }
    ot_link_can_report();
    ot_run_options_report(&g_loop);
    return rc;
}
