/* main.c: omnitrack-fw, the firmware on the posix board over the LCM link, as a bench process.
 * usage: omnitrack-fw --lcm-url URL --prefix PREFIX */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "ot_link_lcm.h"
#include "ot_board_posix.h"
#include "ot_loop.h"
#include "ot_protocol.h"
#include "ot_run_options.h"

#define STR_(x) #x
#define STR(x)  STR_(x)

static ot_loop_t g_loop;

static void usage(FILE *to)
{
    fprintf(
        to,
        "usage: omnitrack-fw --lcm-url URL --prefix PREFIX\n%s"
        "Runs the firmware against the bench: <PREFIX>SENSORS, <PREFIX>RUN and <PREFIX>PATH in,\n"
        "<PREFIX>ACTUATORS and <PREFIX>TELEMETRY out. Exits 0 on a stop command (run_control_t command " STR(
            OT_CMD_STOP) ").\n",
        ot_run_options_usage);
}

int main(int argc, char **argv)
{
    ot_board_posix_die_with_parent();
    const char *url = NULL;
    const char *prefix = NULL;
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
        const int shared = ot_run_option(&g_loop, argv[i], argv[i + 1]);
        if (shared < 0) {
            return 2;
        }
        if (shared > 0) {
            i++;
        } else if (strcmp(argv[i], "--lcm-url") == 0) {
            url = argv[++i];
        } else if (strcmp(argv[i], "--prefix") == 0) {
            prefix = argv[++i];
        } else {
            fprintf(stderr, "error: unknown argument '%s'\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    if ((url == NULL) || (prefix == NULL)) {
        fprintf(stderr, "error: --lcm-url and --prefix are required\n");
        usage(stderr);
        return 2;
    }
    if (ot_run_options_session(&g_loop) < 0) {
        return 2;
    }
    if (g_loop.session_given) {
        ot_link_lcm_set_session(g_loop.session);
    }
    ot_link_lcm_configure(url, prefix);
    const int rc = ot_loop_lockstep(&g_loop);
    if (rc != 0) {
        ot_board_posix_report_failure((int)g_loop.failed);
    }
    ot_run_options_report(&g_loop);
    if (ot_link_lcm_refused() > 0u) {
        fprintf(stderr, "lcm: %u messages refused before decoding (size or length fields)\n",
                (unsigned)ot_link_lcm_refused());
    }
    if (ot_link_lcm_failed()) {
        fprintf(stderr, "error: some LCM messages could not be published\n");
        return 1;
    }
    return rc;
}
