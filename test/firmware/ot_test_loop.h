/* ot_test_loop.h: the loop that the protocol suites drive: the test port cleared, then the
 * application and the protocol layer initialised, disarmed. Formats: those of ot_loop.h. */
#ifndef OT_TEST_LOOP_H
#define OT_TEST_LOOP_H

#include <string.h>

#include "ot_loop.h"
#include "ot_test_port.h"

/* Clears the port's record and `loop`, and initialises its application and protocol layer:
 * 0, or -1 (a cmocka setup's failure) where either refuses. */
static inline int tl_init(ot_loop_t *loop)
{
    tp_reset();
    memset(loop, 0, sizeof *loop);
    if ((ot_app_init(&loop->app) != OT_OK) || (ot_proto_init(&loop->proto, &loop->app) != OT_OK)) {
        return -1;
    }
    return 0;
}

#endif /* OT_TEST_LOOP_H */
