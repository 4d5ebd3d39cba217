// fuzz_lcmgen_cpp.cpp: libFuzzer harness: lcm-gen's C++ decoder of every LCM type, behind its
// shape check (ot_lcm_check.h), as the plant's inbox calls them. The first byte picks the type
// (low 7 bits) and whether its real fingerprint goes first (bit 7). A message the check passes
// must decode whole and encode back to its own bytes; one it fails never reaches the decoder.
// The message sits in a buffer of its exact size, so ASan sees any read of the check outside it.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#define OT_LCM_CHECK_WITH_TYPES
#include "ot_lcm_check.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t *data, std::size_t size);

namespace
{

template <class T> void one(const std::uint8_t *b, std::size_t n, std::uint64_t fingerprint)
{
    if (static_cast<std::uint64_t>(T::getHash()) != fingerprint)
        __builtin_trap();
    if (!ot_lcm_check(static_cast<const T *>(nullptr), b, n))
        return;
    T m;
    if (m.decode(b, 0, static_cast<int>(n)) != static_cast<int>(n))
        __builtin_trap();
    std::vector<std::uint8_t> again(n);
    if (m.getEncodedSize() != static_cast<int>(n)
        || m.encode(again.data(), 0, static_cast<int>(n)) != static_cast<int>(n)
        || std::memcmp(again.data(), b, n) != 0)
        __builtin_trap();
}

struct Type {
    void (*one)(const std::uint8_t *b, std::size_t n, std::uint64_t fingerprint);
    std::uint64_t fingerprint;
};

#define ENTRY(pkg, T) { &one<pkg::T>, OT_LCM_FINGERPRINT_##T },
const Type kTypes[] = { OT_LCM_TYPES(ENTRY) };
constexpr std::size_t kNTypes = sizeof kTypes / sizeof kTypes[0];

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t *data, std::size_t size)
{
    if (size < 1u || size > 65536u)
        return 0;
    const Type &t = kTypes[(data[0] & 0x7Fu) % kNTypes];
    const std::size_t head = (data[0] & 0x80u) != 0u ? 8u : 0u;
    std::vector<std::uint8_t> b(head + size - 1u);
    for (std::size_t k = 0; k < head; k++)
        b[k] = static_cast<std::uint8_t>(t.fingerprint >> (56u - 8u * k)); // big-endian, as lcm-gen writes it
    if (size > 1u)
        std::memcpy(b.data() + head, data + 1, size - 1u);
    t.one(b.data(), b.size(), t.fingerprint);
    return 0;
}
