/* ot_run_options.c: the shared options of the posix bench executables. */
#define _POSIX_C_SOURCE 200809L
#include "ot_run_options.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ot_protocol.h"

const char ot_run_options_usage[] =
    "       [--safe-state coast|brake|hold] [--link-timeout-ms N] [--stall-ms N] [--track-error-mm N]\n"
    "       (0 turns a timeout or a bound off; the session comes from $" OT_RUN_SESSION_ENV ")\n";

/* A whole decimal number in [lo, hi], or -1. */
static long long whole(const char *text, long long lo, long long hi)
{
    char *end = NULL;
    const long long v = strtoll(text, &end, 10);
    return ((*text >= '0') && (*text <= '9') && (*end == '\0') && (v >= lo) && (v <= hi)) ? v : -1;
}

int ot_run_options_begin(ot_loop_t *l)
{
    if (ot_app_init(&l->app) != OT_OK) {
        return 0;
    }
    ot_app_safety_defaults(&l->app, &l->safety);
    l->safety_given = 1;
    return 1;
}

static int bad(const char *flag, const char *what, const char *value)
{
    fprintf(stderr, "error: %s: %s, got '%s'\n", flag, what, value);
    return -1;
}

int ot_run_option(ot_loop_t *l, const char *flag, const char *value)
{
    long long v;
    ot_safety_config_t *c = &l->safety;
    if (strcmp(flag, "--safe-state") == 0) {
        if (strcmp(value, "coast") == 0) {
            c->safe_state = OT_SAFE_COAST;
        } else if (strcmp(value, "brake") == 0) {
            c->safe_state = OT_SAFE_BRAKE;
        } else if (strcmp(value, "hold") == 0) {
            c->safe_state = OT_SAFE_HOLD;
        } else {
            return bad(flag, "coast, brake or hold", value);
        }
    } else if (strcmp(flag, "--link-timeout-ms") == 0) {
        if ((v = whole(value, 0, 60000)) < 0) {
            return bad(flag, "milliseconds 0..60000", value);
        }
        c->link_timeout_us = (uint32_t)v * 1000u;
    } else if (strcmp(flag, "--stall-ms") == 0) {
        if ((v = whole(value, 0, 60000)) < 0) {
            return bad(flag, "milliseconds 0..60000", value);
        }
        c->stall_time_us = (uint32_t)v * 1000u;
    } else if (strcmp(flag, "--track-error-mm") == 0) {
        if ((v = whole(value, 0, 100000)) < 0) {
            return bad(flag, "millimetres 0..100000", value);
        }
        c->track_error_limit = (q11_20_t)((v * (long long)OT_Q20_ONE) / 1000);
    } else {
        return 0;
    }
    return 1;
}

int ot_run_options_session(ot_loop_t *l)
{
    const char *text = getenv(OT_RUN_SESSION_ENV);
    if (text == NULL) {
        return 0;
    }
    uint64_t s = 0u;
    size_t n = 0u;
    for (; text[n] != '\0'; n++) {
        const char ch = text[n];
        const int digit = ((ch >= '0') && (ch <= '9'))   ? (ch - '0')
                          : ((ch >= 'a') && (ch <= 'f')) ? (ch - 'a' + 10)
                          : ((ch >= 'A') && (ch <= 'F')) ? (ch - 'A' + 10)
                                                         : -1;
        if ((digit < 0) || (n >= 16u)) {
            fprintf(stderr, "error: $%s: 1 to 16 hex digits\n", OT_RUN_SESSION_ENV);
            return -1;
        }
        s = (s << 4) | (uint64_t)digit;
    }
    if (n == 0u) {
        fprintf(stderr, "error: $%s: 1 to 16 hex digits\n", OT_RUN_SESSION_ENV);
        return -1;
    }
    l->session = s;
    l->session_given = 1;
    return 1;
}

void ot_run_options_report(const ot_loop_t *l)
{
    if (l->proto.foreign > 0u) {
        fprintf(
            stderr,
            "firmware: %u foreign messages refused (another session, a second sender, or a change mid-run)\n",
            (unsigned)l->proto.foreign);
    }
    if (l->app.safety.tripped != 0u) {
        fprintf(stderr, "firmware: the failsafe tripped (status 0x%05x)\n", (unsigned)l->app.safety.tripped);
    }
}
