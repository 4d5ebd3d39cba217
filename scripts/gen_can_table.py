"""Generates a table of every message and signal of the DBC over the cantools-generated C code,
so that one test tool can pack and unpack any frame by name (firmware/tools/can_pack.c).

usage: gen_can_table.py DBC OUT.c     (the generated ot_can.h must sit beside OUT.c's includes)
"""

import sys

import cantools
from cantools.database.can.c_source import camel_to_snake_case

from genio import write_atomic


def c_type(sig) -> tuple[int, bool]:
    bits = next(n for n in (8, 16, 32, 64) if sig.length <= n)
    return bits // 8, sig.is_signed


def generate(db) -> str:
    out = [
        "/* ot_can_table.c: generated from the DBC by scripts/gen_can_table.py; do not edit. */",
        "#include <stddef.h>",
        '#include "ot_can.h"',
        '#include "ot_can_table.h"',
        "",
    ]
    rows = []
    for m in db.messages:
        snake = camel_to_snake_case(m.name)
        struct = f"struct ot_can_{snake}_t"
        out.append(f"static int pack_{snake}(uint8_t *d, const void *s, size_t n)")
        out.append(f"{{\n    return ot_can_{snake}_pack(d, (const {struct} *)s, n);\n}}")
        out.append(f"static int unpack_{snake}(void *s, const uint8_t *d, size_t n)")
        out.append(f"{{\n    return ot_can_{snake}_unpack(({struct} *)s, d, n);\n}}")
        out.append(f"static const ot_can_sig_desc_t sig_{snake}[] = {{")
        for s in m.signals:
            size, signed = c_type(s)
            field = camel_to_snake_case(s.name)
            out.append(
                f'    {{ "{s.name}", offsetof({struct}, {field}), {size}u, {int(signed)}u }},'
            )
        out.append("};")
        rows.append(
            f'    {{ "{m.name}", {m.frame_id}u, {m.length}u, sizeof({struct}), pack_{snake}, '
            f"unpack_{snake}, {len(m.signals)}u, sig_{snake} }},"
        )
    out.append("const ot_can_msg_desc_t ot_can_table[] = {")
    out += rows
    out.append("};")
    out.append(f"const unsigned ot_can_table_n = {len(db.messages)}u;")
    return "\n".join(out) + "\n"


def main(argv) -> int:
    if len(argv) != 3:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    try:
        db = cantools.database.load_file(argv[1])
    except Exception as exc:  # cantools raises several kinds for a bad file
        print(f"error: {argv[1]}: {exc}", file=sys.stderr)
        return 2
    write_atomic(argv[2], generate(db))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
