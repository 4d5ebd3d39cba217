/* fuzz_proto.c: libFuzzer harness: the protocol layer's records straight from the input
 * (any kind, any field values), as a link that validates nothing would hand them over:
 * configuration validation, all-or-nothing path assembly, replay and sequence checks, clock
 * ticks, heartbeats and announced sessions with the supervisor polled after each record as time
 * passes, and the control law on whatever the odometry and the trajectory are given. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "ot_loop.h"
#include "ot_test_port.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ot_loop_t loop;
    tp_reset();
    tp.end_is_none = 1;
    tp.wrap = 1;
    tp.follow = (int)(size & 1u); /* half the inputs on a board whose clock follows the samples */
    if ((ot_app_init(&loop.app) != OT_OK) || (ot_proto_init(&loop.proto, &loop.app) != OT_OK)) {
        __builtin_trap();
    }
    const size_t rec = 1u + sizeof(ot_msg_t);
    for (size_t at = 0; at + rec <= size; at += rec) {
        ot_msg_t m;
        memcpy(&m, &data[at + 1u], sizeof m);
        m.kind = (ot_msg_kind_t)(data[at] % ((unsigned)OT_MSG_FAULT_TRIGGER + 1u));
        (void)ot_proto_handle(&loop.proto, &m);
        tp.now_us += (uint64_t)(data[at] >> 4) * 2000u; /* up to 30 ms between records */
        ot_proto_poll(&loop.proto);
    }
    return 0;
}
