/* fuzz_frames.c: libFuzzer harness: the input as raw CAN frames (2 bytes identifier, 1 byte
 * length, 8 bytes data each), sealed with a valid CRC when the first byte says so, so the
 * decoder's accepting paths (configuration, path words, samples) are reached, then through the
 * protocol layer. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "ot_can_codec.h"
#include "ot_can_e2e.h"
#include "ot_loop.h"
#include "ot_test_port.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ot_loop_t loop;
    static ot_can_codec_t codec;
    if (size < 1u) {
        return 0;
    }
    tp_reset();
    tp.end_is_none = 1;
    tp.wrap = 1;
    if ((ot_app_init(&loop.app) != OT_OK) || (ot_proto_init(&loop.proto, &loop.app) != OT_OK)) {
        __builtin_trap();
    }
    ot_can_codec_init(&codec, 1u, 10u, 1000u);
    const uint8_t seal = data[0];
    for (size_t at = 1; at + 11u <= size; at += 11u) {
        ot_can_frame_t f;
        f.id = (uint16_t)(((data[at] << 8) | data[at + 1u]) & 0x7FF);
        f.len = data[at + 2u] % 10u; /* 9: a wrong length */
        memcpy(f.data, &data[at + 3u], 8u);
        if ((seal & 1u) && (f.len <= 8u)) {
            ot_can_e2e_seal(&f);
        }
        ot_msg_t m;
        if (ot_can_decode(&codec, &f, &m)) {
            (void)ot_proto_handle(&loop.proto, &m);
        }
    }
    return 0;
}
