/* fuzz_lcm.c: libFuzzer harness: the posix LCM link's message handlers on any bytes. The first
 * byte picks the channel (SENSORS, RUN, PATH); the rest is the message, given a real
 * fingerprint when the second byte says so, so the sizing and lcm-gen's decoders both see
 * hostile lengths. Every record that comes out goes through the protocol layer. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "ot_link_lcm.h"
#include "ot_loop.h"
#include "omnitrack_path_t.h"
#include "omnitrack_run_control_t.h"
#include "omnitrack_sensors_t.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ot_loop_t loop;
    static uint8_t buf[4096];
    if ((size < 2u) || (size - 2u + 8u > sizeof buf)) {
        return 0;
    }
    if ((ot_app_init(&loop.app) != OT_OK) || (ot_proto_init(&loop.proto, &loop.app) != OT_OK)) {
        __builtin_trap();
    }
    static const char *const channel[3] = { "SENSORS", "RUN", "PATH" };
    const unsigned which = data[0] % 3u;
    size_t n = 0;
    if (data[1] & 1u) {
        /* the 8-byte fingerprint lcm-gen checks first, big-endian */
        const uint64_t fp = (which == 0u)   ? __omnitrack_sensors_t_get_hash()
                            : (which == 1u) ? __omnitrack_run_control_t_get_hash()
                                            : __omnitrack_path_t_get_hash();
        for (unsigned k = 0; k < 8u; k++) {
            buf[n++] = (uint8_t)(fp >> (56u - 8u * k));
        }
    }
    memcpy(&buf[n], &data[2], size - 2u);
    n += size - 2u;
    ot_link_lcm_inject(channel[which], buf, (uint32_t)n);
    ot_msg_t m;
    while (ot_link_lcm_take(&m)) {
        (void)ot_proto_handle(&loop.proto, &m);
    }
    return 0;
}
