"""Generates ot_lcm_check.h: a shape check for every LCM type of hil/msg, to run before any
lcm-gen decoder in C or C++ sees a message.

usage: gen_lcm_check.py protocol.toml TYPE.lcm... --c OUT.h

lcm-gen's decoders trust the lengths inside a message: `__int32_t_decode_array` computes
`sizeof(int32_t) * elements` in an int, so a count of 2^31-1 wraps its bounds check and the
decoder reads far past the buffer; a string length of 0 or less reaches malloc and assign. For
each type, `ot_lcm_check_<type>(buf, len)` walks the encoding (the fingerprint, then the fields
in order), holds every length field within [0, its bound] (a constant of protocol.toml, by
BOUNDS below, else the bytes left in the message) and says whether the message is well-formed
and exactly len bytes long, never reading outside them. Strings must end in their one NUL, so a
checked message re-encodes to the same bytes. The fingerprints are computed here as lcm-gen
computes them; the fuzz harnesses compare them with lcm-gen's.

A type that nests another LCM type is refused: no message of hil/msg does, and the check would
need the nested type's walk and hash.
"""

import argparse
import os
import re
import sys

from gen_protocol import SourceError, load
from genio import write_atomic

# The largest value of a length field, as the constant of protocol.toml that bounds it (by its
# generated name). A length field not named here is bounded by the bytes left in the message.
BOUNDS = {
    ("path_t", "n_segments"): "PATH_MAX_SEGMENTS",  # the segments the firmware holds
    ("plan_t", "n_knots"): "PLAN_MAX_KNOTS",  # the knots the firmware holds
    ("bench_info_t", "path_segments"): "PATH_MAX_SEGMENTS",  # the same path, in SI units
}

SIZES = {
    "int8_t": 1,
    "boolean": 1,
    "byte": 1,
    "int16_t": 2,
    "int32_t": 4,
    "int64_t": 8,
    "float": 4,
    "double": 8,
}
INTEGERS = ("int8_t", "int16_t", "int32_t", "int64_t")
PRIMITIVES = (*SIZES, "string")
WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
TOKEN = re.compile(r"\s*(?:([A-Za-z_][A-Za-z0-9_.]*)|(-?[0-9][0-9A-Za-z.+-]*)|(.))", re.S)


class Field:
    def __init__(self, type_: str, name: str, dims: list, dims_text: list[str]):
        self.type, self.name, self.dims = type_, name, dims
        self.dims_text = dims_text  # as written: lcm-gen hashes the text


class Struct:
    def __init__(self, package: str, name: str, source: str):
        self.package, self.name, self.source = package, name, source
        self.fields: list[Field] = []


def tokens(text: str, path: str) -> list[str]:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", " ", text)
    out, at = [], 0
    while at < len(text):
        m = TOKEN.match(text, at)
        if m is None or m.end() == at:
            break
        at = m.end()
        tok = m.group(1) or m.group(2) or m.group(3)
        if tok is not None and tok.strip():
            out.append(tok)
    if text[at:].strip():
        raise SourceError(f"{path}: cannot read past offset {at}")
    return out


def parse(path: str) -> list[Struct]:
    try:
        with open(path, encoding="utf-8") as f:
            toks = tokens(f.read(), path)
    except OSError as exc:
        raise SourceError(f"{path}: {exc.strerror}") from None
    at = 0

    def take(expect=None):
        nonlocal at
        if at >= len(toks):
            raise SourceError(f"{path}: ends early" + (f", expected '{expect}'" if expect else ""))
        tok = toks[at]
        if expect is not None and tok != expect:
            raise SourceError(f"{path}: expected '{expect}', got '{tok}'")
        at += 1
        return tok

    package = ""
    if toks[:1] == ["package"]:
        take()
        package = take()
        take(";")
    if not package:
        raise SourceError(f"{path}: no package")
    structs = []
    while at < len(toks):
        take("struct")
        s = Struct(package, take(), os.path.basename(path))
        take("{")
        while True:
            if at >= len(toks):
                raise SourceError(f"{path}: {s.name}: ends early, expected '}}'")
            if toks[at] == "}":
                break
            if toks[at] == "const":
                while take() != ";":  # a constant is not encoded
                    pass
                continue
            type_ = take()
            while True:
                name = take()
                if not WORD.fullmatch(name):
                    raise SourceError(f"{path}: {s.name}: bad field name '{name}'")
                dims, text = [], []
                while toks[at : at + 1] == ["["]:
                    take("[")
                    d = take()
                    try:
                        dims.append(int(d, 0) if not WORD.fullmatch(d) else d)
                    except ValueError:
                        raise SourceError(f"{path}: {s.name}.{name}: bad dimension '{d}'") from None
                    text.append(d)
                    take("]")
                s.fields.append(Field(type_, name, dims, text))
                if take() == ";":
                    break
        take("}")
        structs.append(s)
    return structs


def validate(structs: list[Struct], constants: dict) -> None:
    names = {s.name for s in structs}
    if len(names) != len(structs):
        raise SourceError("two LCM types share a name")
    for s in structs:
        where = f"{s.source}: {s.name}"
        seen: dict[str, Field] = {}
        for f in s.fields:
            if f.type not in PRIMITIVES:
                raise SourceError(
                    f"{where}.{f.name}: type {f.type} nests another LCM type (not checked)"
                )
            if f.name in seen:
                raise SourceError(f"{where}: two fields named {f.name}")
            for d in f.dims:
                if isinstance(d, int):
                    if d < 0:
                        raise SourceError(f"{where}.{f.name}: a negative dimension")
                    continue
                src = seen.get(d)
                if src is None or src.type not in INTEGERS or src.dims:
                    raise SourceError(
                        f"{where}.{f.name}: dimension {d} is no integer field before it"
                    )
            seen[f.name] = f
    for (type_name, field), const in BOUNDS.items():
        s = next((s for s in structs if s.name == type_name), None)
        if s is None or not any(f.name == field for f in s.fields):
            raise SourceError(f"BOUNDS: {type_name}.{field} is no field of hil/msg")
        if not any(field in f.dims for f in s.fields):
            raise SourceError(f"BOUNDS: {type_name}.{field} is no length field")
        if const not in constants or constants[const] < 0:
            raise SourceError(f"BOUNDS: {const} is no non-negative constant of protocol.toml")


def fingerprint(s: Struct) -> int:
    """lcm-gen's: a mix of every field's name, primitive type and dimensions, rotated by one."""
    data = []
    for f in s.fields:
        data += [f.name, f.type, len(f.dims)]
        for d, text in zip(f.dims, f.dims_text):
            data += [0 if isinstance(d, int) else 1, text]
    raw = bytearray()
    for x in data:
        if isinstance(x, int):
            raw.append(x % 256)
        else:
            raw.append(len(x) % 256)
            raw += x.encode()
    v = 0x12345678
    for b in raw:
        c = b - 256 if b >= 128 else b  # a C char
        sv = v - 2**64 if v >= 2**63 else v  # int64_t: the shift is arithmetic
        v = (((sv << 8) ^ (sv >> 55)) + c) % 2**64
    return ((v << 1) + (v >> 63)) % 2**64


def product(dims: list) -> tuple[int, list[str]]:
    """The constant part of an array's element count, and its length fields."""
    k, names = 1, []
    for d in dims:
        if isinstance(d, int):
            k *= d
        else:
            names.append(d)
    return k, names


def count_expr(k: int, names: list[str]) -> str:
    expr = f"{k}u"
    for n in names:
        expr = (
            f"ot_lcm_mul({expr}, (uint64_t)count_{n})" if expr != "1u" else f"(uint64_t)count_{n}"
        )
    return expr


def check_function(s: Struct) -> list[str]:
    lengths = [f for f in s.fields if any(f.name in g.dims for g in s.fields)]
    out = [
        f"/* {s.package}.{s.name} ({s.source}): 1 if buf holds exactly one well-formed message of len bytes. */",
        f"static inline int ot_lcm_check_{s.name}(const void *buf, size_t len)",
        "{",
        "    ot_lcm_cursor_t c;",
    ]
    out += [f"    int64_t count_{f.name} = 0;" for f in lengths]
    out += [
        f"    if (!ot_lcm_open(&c, buf, len, OT_LCM_FINGERPRINT_{s.name})) {{",
        "        return 0;",
        "    }",
    ]
    fixed, fixed_names = 0, []

    def step(cond: str, what: str):
        out.extend([f"    if (!{cond}) {{ /* {what} */", "        return 0;", "    }"])

    def flush():
        nonlocal fixed, fixed_names
        if fixed:
            step(f"ot_lcm_skip(&c, 1u, {fixed}u)", ", ".join(fixed_names))
        fixed, fixed_names = 0, []

    for f in s.fields:
        k, names = product(f.dims)
        shape = f.name + "".join(f"[{d}]" for d in f.dims)
        if f in lengths:
            flush()
            bound = BOUNDS.get((s.name, f.name))
            limit = f"(int64_t)OT_{bound}" if bound else "INT32_MAX"
            step(
                f"ot_lcm_count(&c, {SIZES[f.type]}u, {limit}, &count_{f.name})",
                f"{f.name}: 0..{bound or 'the bytes left'}",
            )
        elif f.type == "string":
            flush()
            step(f"ot_lcm_strings(&c, {count_expr(k, names)})", shape)
        elif not names:
            fixed += k * SIZES[f.type]
            fixed_names.append(shape)
        else:
            flush()
            step(f"ot_lcm_skip(&c, {count_expr(k, names)}, {SIZES[f.type]}u)", shape)
    flush()
    out += ["    return c.at == len;", "}", ""]
    return out


HELPERS = r"""
/* Where a check stands in a message. */
typedef struct {
    const uint8_t *b;
    size_t len;
    size_t at; /* bytes read, at most len */
} ot_lcm_cursor_t;

/* a * b, or UINT64_MAX where it would overflow: a count no message can hold. */
static inline uint64_t ot_lcm_mul(uint64_t a, uint64_t b)
{
    return ((a != 0u) && (b > UINT64_MAX / a)) ? UINT64_MAX : a * b;
}

/* n elements of size bytes each, if that many are left. */
static inline int ot_lcm_skip(ot_lcm_cursor_t *c, uint64_t n, size_t size)
{
    if (n > (uint64_t)((c->len - c->at) / size)) {
        return 0;
    }
    c->at += (size_t)n * size;
    return 1;
}

/* A big-endian signed integer of size bytes (1, 2, 4 or 8). */
static inline int ot_lcm_int(ot_lcm_cursor_t *c, size_t size, int64_t *v)
{
    if (c->len - c->at < size) {
        return 0;
    }
    uint64_t u = 0u;
    for (size_t k = 0; k < size; k++) {
        u = (u << 8) | c->b[c->at + k];
    }
    if ((size < 8u) && (((u >> (8u * size - 1u)) & 1u) != 0u)) {
        u |= UINT64_MAX << (8u * size); /* sign-extended */
    }
    *v = (u > (uint64_t)INT64_MAX) ? -(int64_t)(~u) - 1 : (int64_t)u;
    c->at += size;
    return 1;
}

/* A length field: 0..bound. The decoders take counts as int, so no bound passes INT32_MAX. */
static inline int ot_lcm_count(ot_lcm_cursor_t *c, size_t size, int64_t bound, int64_t *n)
{
    return ot_lcm_int(c, size, n) && (*n >= 0) && (*n <= bound) && (*n <= INT32_MAX);
}

/* n strings: each an int32 length 1.. with its bytes, the last of them the only NUL. */
static inline int ot_lcm_strings(ot_lcm_cursor_t *c, uint64_t n)
{
    for (uint64_t k = 0; k < n; k++) {
        int64_t size = 0;
        if (!ot_lcm_int(c, 4u, &size) || (size < 1) || ((uint64_t)size > (uint64_t)(c->len - c->at))) {
            return 0;
        }
        const uint8_t *s = c->b + c->at;
        if (memchr(s, 0, (size_t)size) != (const void *)(s + size - 1)) {
            return 0;
        }
        c->at += (size_t)size;
    }
    return 1;
}

/* A message opens with its type's 8-byte fingerprint; the decoders take lengths as int. */
static inline int ot_lcm_open(ot_lcm_cursor_t *c, const void *buf, size_t len, uint64_t fingerprint)
{
    c->b = (const uint8_t *)buf;
    c->len = len;
    c->at = 0u;
    int64_t fp = 0;
    return (buf != NULL) && (len <= (size_t)INT32_MAX) && ot_lcm_int(c, 8u, &fp)
           && ((uint64_t)fp == fingerprint);
}
"""


def c_header(structs: list[Struct]) -> str:
    lines = [
        "/* ot_lcm_check.h: the shape of every LCM message, checked before a generated decoder sees it",
        " * (lcm-gen's trust the lengths inside). Generated from the .lcm files and protocol.toml; do not edit. */",
        "#ifndef OT_LCM_CHECK_H",
        "#define OT_LCM_CHECK_H",
        "",
        "#include <stddef.h>",
        "#include <stdint.h>",
        "#include <string.h>",
        "",
        '#include "ot_protocol.h"',
        "",
        "/* X(package, type) for every type. */",
        "#define OT_LCM_TYPES(X) " + " ".join(f"X({s.package}, {s.name})" for s in structs),
        "",
        "/* Each type's fingerprint, as lcm-gen computes it. */",
    ]
    lines += [f"#define OT_LCM_FINGERPRINT_{s.name} 0x{fingerprint(s):016x}ull" for s in structs]
    lines += [
        "",
        "/* With OT_LCM_CHECK_WITH_TYPES, the generated types of the language too. */",
        "#if defined(OT_LCM_CHECK_WITH_TYPES) && defined(__cplusplus)",
    ]
    lines += [f'#include "{s.package}/{s.name}.hpp"' for s in structs]
    lines += ["#elif defined(OT_LCM_CHECK_WITH_TYPES)"]
    lines += [f'#include "{s.package}_{s.name}.h"' for s in structs]
    lines += ["#endif", HELPERS.rstrip("\n"), ""]
    for s in structs:
        lines += check_function(s)
    lines += [
        "#ifdef __cplusplus",
        "/* ot_lcm_check(static_cast<const T *>(nullptr), buf, len): the check of type T. */",
    ]
    for s in structs:
        lines += [
            f"namespace {s.package}",
            "{",
            f"class {s.name};",
            "}",
            f"static inline int ot_lcm_check(const {s.package}::{s.name} *, const void *buf, size_t len)",
            "{",
            f"    return ot_lcm_check_{s.name}(buf, len);",
            "}",
        ]
    lines += ["#endif", "", "#endif /* OT_LCM_CHECK_H */", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("protocol")
    parser.add_argument("types", nargs="+")
    parser.add_argument("--c", dest="c_out", required=True)
    args = parser.parse_args(argv)
    try:
        constants = {name: value for name, value, _ in load(args.protocol)}
        structs = [s for path in sorted(args.types) for s in parse(path)]
        validate(structs, constants)
    except SourceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    write_atomic(args.c_out, c_header(structs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
