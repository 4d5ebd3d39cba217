"""Generates every carrier of the run interface from hil/msg/run.toml: the LCM structs' run
fields, the DBC's CONFIG_* signals, the C records of the run options with their range checks,
the plant's parameters (plant_params.hpp), and the tables of both in docs/interfaces.md.

usage: gen_run_fields.py run.toml [--lcm IN.lcm.in OUT.lcm]... [--dbc IN.dbc OUT.dbc]
                         [--c OUT.h] [--plant-hpp OUT.hpp] [--doc FILE [--check]]
Each output is written to a temporary file and renamed, so a failed run leaves no half file.
A schema the generator cannot honour is refused in one line, with exit status 2.
"""

import argparse
import os
import re
import sys

from genio import write_atomic
from run_schema import (
    CONFIG_FRAMES,
    Q20,
    TYPES,
    SchemaError,
    load_all,
    options,
    wire_range,
)

DOC_BEGIN = "<!-- run-fields: generated from hil/msg/run.toml by scripts/gen_run_fields.py -->"
DOC_END = "<!-- run-fields: end -->"
PLANT_BEGIN = "<!-- plant-params: generated from hil/msg/run.toml by scripts/gen_run_fields.py -->"
PLANT_END = "<!-- plant-params: end -->"
MARK = re.compile(r"^(\s*)// @run-fields (all|log)\s*$")


def _cpp_number(v) -> str:
    return repr(float(v)) if isinstance(v, float) else str(v)


def plant_header(params, source: str) -> str:
    """The plant's Params struct with its defaults, and PLANT_PARAMS(X): X(kind, name, check)
    for its --set setters and its own checks (hil/plant/src/params.cpp)."""
    cpp = {
        "real": "double",
        "integer": "int",
        "flag": "bool",
        "vector3": "std::array<double, 3>",
        "seed": "std::uint64_t",
    }
    lines = [
        f"// plant_params.hpp: the true plant's parameters of {source}, generated; do not edit.",
        "// Formats: SI units as the names say; counts and steps as integers.",
        "#pragma once",
        "",
        "#include <array>",
        "#include <cstdint>",
        "",
        "namespace plant",
        "{",
        "",
        "struct Params {",
    ]
    for p in params:
        d = p["default"]
        if p["type"] == "vector3":
            value = "{ " + ", ".join(_cpp_number(float(v)) for v in d) + " }"
            lines.append(f"    {cpp['vector3']} {p['name']}{value}; // {p['doc']}")
        else:
            text = ("true" if d else "false") if p["type"] == "flag" else _cpp_number(d)
            lines.append(f"    {cpp[p['type']]} {p['name']} = {text}; // {p['doc']}")
    lines += [
        "};",
        "",
        "} // namespace plant",
        "",
        "// X(type, name, check) for every parameter, in the order above.",
    ]
    lines.append("#define PLANT_PARAMS(X) \\")
    lines += [f"    X({p['type']}, {p['name']}, {p['check']}) \\" for p in params]
    lines += ["", ""]
    return "\n".join(lines)


def plant_table(params) -> str:
    rows = [
        PLANT_BEGIN,
        "",
        "| parameter | type | unit | default | range | the plant refuses | robot file | plant set | campaign vary | meaning |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    refuses = {"positive": "<= 0", "non_negative": "< 0", "at_least_one": "< 1", "any": "—"}
    for p in params:
        rng = f"[{p['range'][0]:g}, {p['range'][1]:g}]" if "range" in p else "the bench's"
        d = p["default"]
        default = ", ".join(f"{v:g}" for v in d) if isinstance(d, list) else f"{d:g}"
        robot = f"`{p['robot']['key']}`" if "robot" in p else "—"
        rows.append(
            f"| `{p['name']}` | {p['type']} | {p.get('unit') or '—'} | {default} | {rng} | "
            f"{refuses[p['check']]} | {robot} | {'yes' if p.get('set') else '—'} | "
            f"{'yes' if p.get('vary') else '—'} | {p['doc'].replace('|', chr(92) + '|')} |"
        )
    rows += ["", PLANT_END]
    return "\n".join(rows)


# --- LCM ---------------------------------------------------------------------------------


def _lcm_line(f: dict, indent: str) -> str:
    decl = TYPES[f["type"]][0]
    name = f["name"] + ("[3]" if f["type"] == "pose" else "")
    unit = f" ({f['unit']})" if f.get("unit") else ""
    return f"{indent}{decl:<8}{name};{' ' * max(1, 22 - len(name))}// {f['doc']}{unit}"


def lcm(fields, template: str, source: str) -> str:
    out = []
    for line in template.splitlines():
        m = MARK.match(line)
        if m is None:
            out.append(line)
            continue
        chosen = fields if m.group(2) == "all" else [f for f in fields if f.get("log")]
        out.append(f"{m.group(1)}// the run fields of {source}, generated")
        out.extend(_lcm_line(f, m.group(1)) for f in chosen)
    return "\n".join(out) + "\n"


# --- DBC ---------------------------------------------------------------------------------

BO = re.compile(r"^BO_ (\d+) (\w+): (\d+) (\w+)")
SG = re.compile(r"^ SG_ (\w+) : (\d+)\|(\d+)@")


def dbc(fields, template: str, where: str) -> str:
    """The template with each CONFIG_* frame's run-field signals and their comments added,
    refusing a signal that overlaps another in its frame."""
    signals = {fr: [] for fr in CONFIG_FRAMES}
    for f in fields:
        for s in f["can_signals"]:
            signals[s["frame"]].append((f, s))
    lines = template.splitlines()
    out, ids, frame, used = [], {}, None, {}
    for line in lines:
        bo = BO.match(line)
        if bo:
            frame = bo.group(2)
            ids[frame] = int(bo.group(1))
            used[frame] = [(n, int(a), int(b)) for n, a, b in _template_signals(lines, line)]
            out.append(line)
            for f, s in signals.get(frame, []):
                _claim(used[frame], s, frame, where)
                lo, hi = _signal_range(s)
                sign = "-" if s["signed"] else "+"
                out.append(
                    f" SG_ {s['signal']} : {s['start']}|{s['bits']}@1{sign} (1,0) "
                    f'[{lo}|{hi}] "{s["unit"]}" CONTROLLER'
                )
            continue
        out.append(line)
    for fr in CONFIG_FRAMES:
        if fr not in ids:
            raise SchemaError(f"{where}: the template has no frame {fr}")
    comments = [
        f'CM_ SG_ {ids[s["frame"]]} {s["signal"]} "{_dbc_text(f, s)}";'
        for f in fields
        for s in f["can_signals"]
    ]
    return "\n".join(out).rstrip("\n") + "\n" + "\n".join(comments) + "\n"


def _template_signals(lines, bo_line):
    i = lines.index(bo_line) + 1
    while i < len(lines) and SG.match(lines[i]):
        m = SG.match(lines[i])
        yield m.group(1), m.group(2), m.group(3)
        i += 1


def _claim(used: list, s: dict, frame: str, where: str) -> None:
    a, b = s["start"], s["start"] + s["bits"]
    for name, start, bits in used:
        if name == s["signal"] or (a < start + bits and start < b):
            raise SchemaError(f"{where}: {frame}.{s['signal']} overlaps {frame}.{name}")
    used.append((s["signal"], s["start"], s["bits"]))


def _signal_range(s: dict) -> tuple[int, int]:
    if s["signed"]:
        return -(1 << (s["bits"] - 1)), (1 << (s["bits"] - 1)) - 1
    return 0, (1 << s["bits"]) - 1


def _dbc_text(f: dict, s: dict) -> str:
    unit = f", {s['unit']}" if s["unit"] else ""
    return f"run_control_t.{f['name']}{unit}: {f['doc']}".replace('"', "'")


# --- C -----------------------------------------------------------------------------------


def _c_wire_range(f: dict) -> tuple[str, str]:
    lo, hi = wire_range(f)
    return (f"({lo})" if lo < 0 else str(lo)), (f"({hi})" if hi < 0 else str(hi))


def c_header(fields, source: str) -> str:
    opts = options(fields)
    lines = [
        f"/* ot_run_fields.h: the run options of {source}, as they travel and as the application",
        " * holds them, generated; do not edit. Formats: bools 0/1, integers, Q11.20 for q20. */",
        "#ifndef OT_RUN_FIELDS_H",
        "#define OT_RUN_FIELDS_H",
        "",
        '#include "ot_types.h"',
        "",
        "/* As a link decodes them: unvalidated. */",
        "typedef struct {",
    ]
    lines += [f"    {TYPES[f['type']][1]} {f['name']}; /* {f['doc']} */" for f in opts]
    if not opts:
        lines.append("    int32_t unused; /* no options: C has no empty struct */")
    lines += [
        "} ot_run_options_wire_t;",
        "",
        "/* As the application holds them: validated. */",
        "typedef struct {",
    ]
    lines += [f"    {TYPES[f['type']][2]} {f['name']};" for f in opts]
    if not opts:
        lines.append("    int32_t unused;")
    lines += ["} ot_run_options_t;", ""]
    lines += [
        "/* Every option at its default, as it travels. */",
        "static inline void ot_run_options_default(ot_run_options_wire_t *w)",
        "{",
    ]
    for f in opts:
        d = f["default"]
        value = int(d) if f["type"] != "q20" else round(d * Q20)
        lines.append(f"    w->{f['name']} = {value};")
    if not opts:
        lines.append("    w->unused = 0;")
    lines += [
        "}",
        "",
        "/* 1 if two configurations carry the same options. */",
        "static inline int ot_run_options_same(const ot_run_options_wire_t *a, const ot_run_options_wire_t *b)",
        "{",
    ]
    same = (
        " && ".join(f"(a->{f['name']} == b->{f['name']})" for f in opts)
        or "(a->unused == b->unused)"
    )
    lines += [f"    return {same};", "}", ""]
    lines += [
        "/* Validates and converts; returns 0, or 1 if an option is outside its range (it is then",
        " * held at its default, and the configuration is refused). */",
        "static inline int ot_run_options_to_app(const ot_run_options_wire_t *w, ot_run_options_t *a)",
        "{",
        "    int refused = 0;",
    ]
    for f in opts:
        n = f["name"]
        if f["type"] == "bool":
            lines.append(f"    a->{n} = (w->{n} != 0) ? 1u : 0u;")
            continue
        lo, hi = _c_wire_range(f)
        d = f["default"] if f["type"] == "int" else round(f["default"] * Q20)
        lines += [
            f"    if ((w->{n} >= {lo}) && (w->{n} <= {hi})) {{",
            f"        a->{n} = w->{n};",
            "    } else {",
            f"        a->{n} = {d};",
            "        refused = 1;",
            "    }",
        ]
    if not opts:
        lines.append("    a->unused = w->unused;")
    lines += ["    return refused;", "}", ""]
    lines.append("/* The options of a decoded run_control_t (lcm-gen's omnitrack_run_control_t);")
    lines.append(" * to_q20 rounds a double to Q11.20 (the LCM codec's). */")
    body = " ".join(
        f"(w)->{f['name']} = (int32_t)(m)->{f['name']};"
        if f["type"] != "q20"
        else f"(w)->{f['name']} = to_q20((m)->{f['name']});"
        for f in opts
    )
    lines += [f"#define OT_RUN_OPTIONS_FROM_LCM(w, m, to_q20) do {{ {body} }} while (0)", ""]
    for fr in CONFIG_FRAMES:
        mine = [f for f in opts for s in f["can_signals"] if s["frame"] == fr]
        body = " ".join(f"(w)->{f['name']} = (int32_t)(m)->{f['name']};" for f in mine)
        lines.append(f"/* The options that {fr} carries, from cantools' unpacked struct. */")
        lines.append(f"#define OT_RUN_OPTIONS_FROM_{fr}(w, m) do {{ {body} }} while (0)")
    lines += [
        "",
        "/* For the tests: each option at a value other than its default, set in the frame that",
        " * carries it, and the check that a record holds them all. */",
        f"#define OT_RUN_OPTIONS_COUNT {len(opts)}u",
    ]
    for fr in CONFIG_FRAMES:
        mine = [f for f in opts for s in f["can_signals"] if s["frame"] == fr]
        body = " ".join(f"(m)->{f['name']} = {_sample(f)};" for f in mine)
        lines.append(f"#define OT_RUN_OPTIONS_SAMPLE_{fr}(m) do {{ {body} }} while (0)")
    check = " && ".join(f"((w)->{f['name']} == {_sample(f)})" for f in opts) or "1"
    lines += [
        f"#define OT_RUN_OPTIONS_SAMPLE_IS(w) ({check})",
        "",
        "#endif /* OT_RUN_FIELDS_H */",
        "",
    ]
    return "\n".join(lines)


def _sample(f: dict) -> str:
    """A wire value other than the default: the end of the range farthest from it."""
    if f["type"] == "bool":
        return "0" if f["default"] else "1"
    lo, hi = wire_range(f)
    d = f["default"] if f["type"] == "int" else round(f["default"] * Q20)
    v = lo if abs(d - lo) > abs(hi - d) else hi
    return f"({v})" if v < 0 else str(v)


# --- docs --------------------------------------------------------------------------------


def _doc_carriers(f: dict) -> str:
    can = (
        ", ".join(
            f"{s['frame']}.{s['signal']} {s['start']}\\|{s['bits']}{' signed' if s['signed'] else ''}"
            + (f" {s['unit']}" if s["unit"] else "")
            for s in f["can_signals"]
        )
        or "—"
    )
    return can


def doc_table(fields, source: str) -> str:
    rows = [
        DOC_BEGIN,
        "",
        "| field | kind | type | unit | range | default | LCM | CAN | C | scenario | campaign | option | meaning |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for f in fields:
        lcm_t = TYPES[f["type"]][0] + ("[3]" if f["type"] == "pose" else "")
        c = f"`options.{f['name']}`" if f["kind"] == "option" else f"`{f['c']}`"
        rng = f"[{f['range'][0]:g}, {f['range'][1]:g}]" if "range" in f else "—"
        default = str(f["default"]).lower() if "default" in f else "—"
        cli = f"`--{f['cli']}`" if "cli" in f else "—"
        if f.get("cli") and f["type"] == "bool":
            cli = f"`--{f['cli']}`, `--no-{f['cli']}`"
        rows.append(
            f"| `{f['name']}` | {f['kind']} | {f['type']} | {f.get('unit') or '—'} | "
            f"{rng} | {default} | `{lcm_t}` | {_doc_carriers(f)} | {c} | "
            f"{'`' + f['scenario'] + '`' if 'scenario' in f else '—'} | "
            f"{'yes' if f.get('campaign') else '—'} | {cli} | {f['doc'].replace('|', chr(92) + '|')} |"
        )
    rows += ["", DOC_END]
    return "\n".join(rows)


def _block(text: str, begin: str, end: str, table: str, where: str) -> str:
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise SchemaError(f"{where}: expected one generated block, {begin} ... {end}")
    head, rest = text.split(begin)
    _, tail = rest.split(end)
    return head + table + tail


def doc(fields, text: str, where: str, source: str, params=()) -> str:
    text = _block(text, DOC_BEGIN, DOC_END, doc_table(fields, source), where)
    return _block(text, PLANT_BEGIN, PLANT_END, plant_table(params), where)


def _read(path: str) -> str:
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise SchemaError(f"{path}: {exc}") from None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source")
    parser.add_argument("--lcm", nargs=2, action="append", default=[], metavar=("IN", "OUT"))
    parser.add_argument("--dbc", nargs=2, metavar=("IN", "OUT"))
    parser.add_argument("--c", dest="c_out")
    parser.add_argument("--plant-hpp", dest="plant_out")
    parser.add_argument("--doc")
    parser.add_argument("--check", action="store_true", help="with --doc: exit 1 if it is stale")
    args = parser.parse_args(argv)
    name = "hil/msg/" + os.path.basename(args.source)
    try:
        fields, params = load_all(args.source)
        outputs = [(out, lcm(fields, _read(src), name)) for src, out in args.lcm]
        if args.dbc:
            outputs.append((args.dbc[1], dbc(fields, _read(args.dbc[0]), args.dbc[0])))
        if args.c_out:
            outputs.append((args.c_out, c_header(fields, name)))
        if args.plant_out:
            outputs.append((args.plant_out, plant_header(params, name)))
        if args.doc:
            old = _read(args.doc)
            new = doc(fields, old, args.doc, name, params)
            if args.check:
                if new != old:
                    print(
                        f"{args.doc}: its table of run fields is stale; run `make docs`",
                        file=sys.stderr,
                    )
                    return 1
            else:
                outputs.append((args.doc, new))
    except SchemaError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for out, text in outputs:
        write_atomic(out, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
