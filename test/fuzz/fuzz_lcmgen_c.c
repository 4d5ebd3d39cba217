/* fuzz_lcmgen_c.c: libFuzzer harness: lcm-gen's C decoder of every LCM type, behind its shape
 * check (ot_lcm_check.h), as the firmware's LCM and SIL links call them. The first byte picks
 * the type (low 7 bits) and whether its real fingerprint goes first (bit 7), so that the check's
 * accepting paths are reached. A message the check passes must decode whole and encode back to
 * its own bytes; one it fails never reaches the decoder. The message sits in a buffer of its
 * exact size, so ASan sees any read of the check outside it. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define OT_LCM_CHECK_WITH_TYPES
#include "ot_lcm_check.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* The check's fingerprint is lcm-gen's; a passed message decodes whole and re-encodes to itself. */
#define ONE(pkg, T)                                                                                          \
    static void one_##T(const uint8_t *b, size_t n)                                                          \
    {                                                                                                        \
        if ((uint64_t)__##pkg##_##T##_get_hash() != OT_LCM_FINGERPRINT_##T) {                                \
            __builtin_trap();                                                                                \
        }                                                                                                    \
        if (!ot_lcm_check_##T(b, n)) {                                                                       \
            return;                                                                                          \
        }                                                                                                    \
        pkg##_##T m;                                                                                         \
        if (pkg##_##T##_decode(b, 0, (int)n, &m) != (int)n) {                                                \
            __builtin_trap();                                                                                \
        }                                                                                                    \
        uint8_t *again = malloc(n);                                                                          \
        if ((again == NULL) || (pkg##_##T##_encoded_size(&m) != (int)n)                                      \
            || (pkg##_##T##_encode(again, 0, (int)n, &m) != (int)n) || (memcmp(again, b, n) != 0)) {         \
            __builtin_trap();                                                                                \
        }                                                                                                    \
        free(again);                                                                                         \
        pkg##_##T##_decode_cleanup(&m);                                                                      \
    }
OT_LCM_TYPES(ONE)

typedef struct {
    void (*one)(const uint8_t *b, size_t n);
    uint64_t fingerprint;
} type_t;

#define ENTRY(pkg, T) { one_##T, OT_LCM_FINGERPRINT_##T },
static const type_t TYPES[] = { OT_LCM_TYPES(ENTRY) };
#define N_TYPES (sizeof TYPES / sizeof TYPES[0])

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if ((size < 1u) || (size > 65536u)) {
        return 0;
    }
    const type_t *t = &TYPES[(data[0] & 0x7Fu) % N_TYPES];
    const size_t head = ((data[0] & 0x80u) != 0u) ? 8u : 0u;
    const size_t n = head + size - 1u;
    uint8_t *b = malloc((n > 0u) ? n : 1u);
    if (b == NULL) {
        return 0;
    }
    for (size_t k = 0; k < head; k++) {
        b[k] = (uint8_t)(t->fingerprint >> (56u - 8u * k)); /* big-endian, as lcm-gen writes it */
    }
    memcpy(b + head, data + 1, size - 1u);
    t->one(b, n);
    free(b);
    return 0;
}
