"""Generates the C header and the Python module of the shared constants from protocol.toml.

usage: gen_protocol.py protocol.toml --c OUT.h --python OUT.py
Each output is written to a temporary file and renamed, so a failed run leaves no half file.
"""

import argparse
import os
import re
import sys
import tomllib

from genio import write_atomic

NAME = re.compile(r"^[a-z][a-z0-9_]*$")
ENV_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")  # [env]: the names of environment variables


class SourceError(Exception):
    pass


def load(path: str) -> list[tuple[str, int | str, str]]:
    """(NAME, value, comment) for every constant; status bits become masks, and [env] holds the
    names of environment variables, as strings."""
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SourceError(f"{path}: {exc}") from None
    out = []
    bits = doc.get("status", {})
    for section, table in doc.items():
        if not (NAME.match(section) and isinstance(table, dict)):
            raise SourceError(f"{path}: [{section}]: expected a table with a lower-case name")
        for key, value in table.items():
            name = f"{section}_{key}".upper()
            if not NAME.match(key):
                raise SourceError(f"{path}: {section}.{key}: lower-case names only")
            if section == "status":
                if not (isinstance(value, int) and 0 <= value < 32):
                    raise SourceError(f"{path}: status.{key}: a bit number 0..31")
                out.append((name, 1 << value, f"bit {value}"))
            elif section == "env":
                if not (isinstance(value, str) and ENV_NAME.match(value)):
                    raise SourceError(
                        f"{path}: env.{key}: an environment variable's name, A-Z 0-9 _"
                    )
                out.append((name, value, "an environment variable"))
            elif section == "status_masks":
                if not (isinstance(value, list) and value and all(v in bits for v in value)):
                    raise SourceError(f"{path}: status_masks.{key}: a list of [status] names")
                out.append(
                    ("STATUS_" + key.upper(), sum(1 << bits[v] for v in value), "+".join(value))
                )
            else:
                if not (
                    isinstance(value, int)
                    and not isinstance(value, bool)
                    and -(2**31) <= value < 2**31
                ):
                    raise SourceError(f"{path}: {section}.{key}: an integer -2^31..2^31-1")
                out.append((name, value, ""))
    names = [n for n, _, _ in out]
    if len(set(names)) != len(names):
        raise SourceError(f"{path}: two constants share a name")
    return out


def c_header(consts, source: str) -> str:
    lines = [
        f"/* ot_protocol.h: constants shared by firmware, plant and bench, generated from {source}.",
        " * Formats: plain integers (codes, counts, microseconds), status masks and the names of\n"
        " * environment variables; do not edit. */",
        "#ifndef OT_PROTOCOL_H",
        "#define OT_PROTOCOL_H",
        "",
    ]
    for name, value, note in consts:
        if isinstance(value, str):
            lines.append(f'#define OT_{name} "{value}"   /* {note} */')
            continue
        # Codes stay int (they are compared with enum-like fields); counts and masks are unsigned.
        code = name.startswith(("CMD_", "TRAJ_", "SAFE_", "FORMAT_")) or value < 0
        if name.startswith("STATUS_"):
            text = f"0x{value:04X}u"
        elif value < 0:
            text = f"({value})"
        else:
            text = f"{value}{'' if code else 'u'}"
        lines.append(f"#define OT_{name} {text}" + (f"   /* {note} */" if note else ""))
    lines += ["", "#endif /* OT_PROTOCOL_H */", ""]
    return "\n".join(lines)


def python_module(consts, source: str) -> str:
    lines = [
        f'"""Constants shared by firmware, plant and bench, generated from {source}; do not edit."""',
        "",
    ]
    lines += [
        f"{name} = {value!r}"
        if isinstance(value, str)
        else f"{name} = {value:#06x}"
        if name.startswith("STATUS_")
        else f"{name} = {value}"
        for name, value, _ in consts
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source")
    parser.add_argument("--c", dest="c_out")
    parser.add_argument("--python", dest="py_out")
    args = parser.parse_args(argv)
    try:
        consts = load(args.source)
    except SourceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    name = os.path.basename(args.source)
    if args.c_out:
        write_atomic(args.c_out, c_header(consts, name))
    if args.py_out:
        write_atomic(args.py_out, python_module(consts, name))
    return 0


if __name__ == "__main__":
    sys.exit(main())
