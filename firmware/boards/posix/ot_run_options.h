/* ot_run_options.h: the options every bench executable on the posix board shares: the safety
 * supervisor's settings and the run's session. Formats: ms, mm, hex. */
#ifndef OT_RUN_OPTIONS_H
#define OT_RUN_OPTIONS_H

#include "ot_loop.h"
#include "ot_protocol.h"

/* The environment variable that carries the run's session identifier (16 hex digits): unlike
 * a command line, the environment of a process is readable only by its own user. Its name is
 * protocol.toml's, which the plant and the bench read too. */
#define OT_RUN_SESSION_ENV OT_ENV_SESSION

/* The usage lines of the shared options. */
extern const char ot_run_options_usage[];

/* The supervisor's defaults for the compiled gains into l; 0 if those gains fail their check
 * (the loop then reports it). */
int ot_run_options_begin(ot_loop_t *l);

/* One flag and its value: 1 if it is a shared option (taken), 0 if it is not, -1 for a value
 * out of range (one line on stderr). */
int ot_run_option(ot_loop_t *l, const char *flag, const char *value);

/* The session from OT_RUN_SESSION_ENV, if set: 1 taken, 0 absent, -1 malformed (one line). */
int ot_run_options_session(ot_loop_t *l);

/* After the run, on stderr: the foreign messages refused and the failsafe's causes, if any. */
void ot_run_options_report(const ot_loop_t *l);

#endif /* OT_RUN_OPTIONS_H */
