/* fuzz_can.c: libFuzzer harness: a byte stream through the SLCAN parser, every frame it yields
 * through the CAN decoder, and every message through the protocol layer (configuration, path
 * assembly, samples) against the recording test port. Nothing may crash or misbehave under
 * ASan and UBSan; a decoded frame must have passed its CRC. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "ot_can_codec.h"
#include "ot_can_e2e.h"
#include "ot_loop.h"
#include "ot_slcan.h"
#include "ot_test_port.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ot_loop_t loop;
    static ot_can_codec_t codec;
    ot_slcan_parser_t parser;
    tp_reset();
    tp.end_is_none = 1;
    tp.wrap = 1;
    if ((ot_app_init(&loop.app) != OT_OK) || (ot_proto_init(&loop.proto, &loop.app) != OT_OK)) {
        __builtin_trap();
    }
    ot_can_codec_init(&codec, 1u, 10u, 1000u);
    ot_slcan_init(&parser);
    for (size_t i = 0; i < size; i++) {
        ot_can_frame_t f;
        if (ot_slcan_feed(&parser, data[i], &f) != OT_SLCAN_FRAME) {
            continue;
        }
        ot_msg_t m;
        if (ot_can_decode(&codec, &f, &m)) {
            if (!ot_can_e2e_intact(&f)) {
                __builtin_trap();
            }
            (void)ot_proto_handle(&loop.proto, &m);
        }
    }
    return 0;
}
