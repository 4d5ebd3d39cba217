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
import tomllib

from genio import write_atomic

NAME = re.compile(r"^[a-z][a-z0-9_]*$")
KINDS = ("core", "option")
# type -> (LCM declaration, C type of ot_msg_config_t's option member, C type in the app's record)
TYPES = {
    "bool": ("int8_t", "int32_t", "uint8_t"),
    "code": ("int8_t", "int32_t", "int32_t"),
    "int": ("int32_t", "int32_t", "int32_t"),
    "q20": ("double", "int32_t", "q11_20_t"),
    "s": ("double", "int64_t", "int64_t"),
    "pose": ("double", None, None),
}
OPTION_TYPES = ("bool", "int", "q20")
KEYS = {"name", "kind", "type", "doc", "unit", "range", "default", "c", "can", "scenario", "cli",
        "campaign", "log"}
CAN_KEYS = {"frame", "signal", "start", "bits", "signed", "unit"}
CONFIG_FRAMES = ("CONFIG_A", "CONFIG_B", "CONFIG_C", "CONFIG_D")
# Q11.20's fraction bits, from protocol.toml's [format] beside this schema's home
PROTOCOL = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "hil", "msg", "protocol.toml")


def _q20() -> int:
    try:
        with open(PROTOCOL, "rb") as fh:
            bits = tomllib.load(fh)["format"]["q20"]
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError) as exc:
        print(f"error: {PROTOCOL}: no format.q20 ({exc})", file=sys.stderr)
        sys.exit(2)
    return 1 << bits


Q20 = _q20()
DOC_BEGIN = "<!-- run-fields: generated from hil/msg/run.toml by scripts/gen_run_fields.py -->"
DOC_END = "<!-- run-fields: end -->"
PLANT_BEGIN = "<!-- plant-params: generated from hil/msg/run.toml by scripts/gen_run_fields.py -->"
PLANT_END = "<!-- plant-params: end -->"
MARK = re.compile(r"^(\s*)// @run-fields (all|log)\s*$")


class SchemaError(Exception):
    pass


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_entry(f: dict, where: str, keys: set, strings: tuple) -> None:
    """The checks a [[field]] and a [[plant]] share: known keys, its strings, its name."""
    unknown = set(f) - keys
    if unknown:
        raise SchemaError(f"{where}: unknown key {sorted(unknown)[0]!r}")
    for key in strings:
        if not isinstance(f.get(key), str) or not f[key]:
            raise SchemaError(f"{where}: {key} must be a non-empty string")
    if not NAME.match(f["name"]):
        raise SchemaError(f"{where}: name {f['name']!r}: lower-case letters, digits and _")


def _check_field(f: dict, where: str) -> None:
    _check_entry(f, where, KEYS, ("name", "kind", "type", "doc"))
    if f["kind"] not in KINDS:
        raise SchemaError(f"{where}: kind must be one of {', '.join(KINDS)}")
    if f["type"] not in TYPES:
        raise SchemaError(f"{where}: type must be one of {', '.join(TYPES)}")
    rng = f.get("range")
    if rng is not None and not (
        isinstance(rng, list) and len(rng) == 2 and all(_is_num(v) for v in rng) and rng[0] <= rng[1]
    ):
        raise SchemaError(f"{where}: range must be [lo, hi] with lo <= hi")
    if f["kind"] == "option":
        if f["type"] not in OPTION_TYPES:
            raise SchemaError(f"{where}: an option's type is one of {', '.join(OPTION_TYPES)}")
        if "c" in f:
            raise SchemaError(f"{where}: an option's C member is options.{f['name']}: no c key")
        _check_default(f, where)
    elif not (isinstance(f.get("c"), str) and NAME.match(f["c"])):
        raise SchemaError(f"{where}: a core field names its ot_msg_config_t member (c)")
    for key in ("campaign", "log"):
        if key in f and not isinstance(f[key], bool):
            raise SchemaError(f"{where}: {key} must be true or false")
        if f.get(key) and f["kind"] != "option":
            raise SchemaError(f"{where}: only an option has {key} = true")
    if "cli" in f and not (isinstance(f["cli"], str) and re.match(r"^[a-z][a-z0-9-]*$", f["cli"])):
        raise SchemaError(f"{where}: cli is the option's name without dashes, e.g. time-scaling")
    if "scenario" in f and not (
        isinstance(f["scenario"], str) and re.match(r"^[a-z_]+\.[a-z0-9_]+$", f["scenario"])
    ):
        raise SchemaError(f"{where}: scenario is table.key")
    if f["kind"] == "core" and ("cli" in f or "scenario" in f):
        raise SchemaError(f"{where}: a core field's scenario key and option are the code's own")


def _check_default(f: dict, where: str) -> None:
    d, t, rng = f.get("default"), f["type"], f.get("range")
    if t == "bool":
        if not isinstance(d, bool):
            raise SchemaError(f"{where}: a bool option's default is true or false")
        if rng is not None:
            raise SchemaError(f"{where}: a bool has no range")
        return
    if rng is None:
        raise SchemaError(f"{where}: an {t} option states its range")
    if not (_is_int(d) if t == "int" else _is_num(d)):
        raise SchemaError(f"{where}: default must be {'an integer' if t == 'int' else 'a number'}")
    if t == "int" and not all(_is_int(v) and -(2**31) <= v < 2**31 for v in rng):
        raise SchemaError(f"{where}: an int's range is integers within int32")
    if t == "q20" and not all(-2048.0 <= v < 2048.0 for v in rng):
        raise SchemaError(f"{where}: a q20's range lies within Q11.20, [-2048, 2048)")
    if not rng[0] <= d <= rng[1]:
        raise SchemaError(f"{where}: default {d} outside its range {rng}")


def _check_can(f: dict, where: str) -> list[dict]:
    sigs = f.get("can", [])
    if not isinstance(sigs, list):
        raise SchemaError(f"{where}: can is a list of signals")
    out = []
    for i, s in enumerate(sigs):
        w = f"{where}.can[{i}]"
        if not isinstance(s, dict) or set(s) - CAN_KEYS:
            raise SchemaError(f"{w}: a table of {', '.join(sorted(CAN_KEYS))}")
        if s.get("frame") not in CONFIG_FRAMES:
            raise SchemaError(f"{w}: frame must be one of {', '.join(CONFIG_FRAMES)}")
        sig = s.get("signal", f["name"])
        if not (isinstance(sig, str) and NAME.match(sig)):
            raise SchemaError(f"{w}: signal must be a lower-case name")
        start, bits = s.get("start"), s.get("bits")
        if not (_is_int(start) and _is_int(bits) and 1 <= bits <= 32 and 0 <= start <= 64 - bits):
            raise SchemaError(f"{w}: start and bits place 1 to 32 bits inside the frame's 64")
        signed = s.get("signed", False)
        if not isinstance(signed, bool):
            raise SchemaError(f"{w}: signed must be true or false")
        out.append({"frame": s["frame"], "signal": sig, "start": start, "bits": bits,
                    "signed": signed, "unit": s.get("unit", "")})
    if f["kind"] == "option":
        if not out:
            raise SchemaError(f"{where}: an option names its CAN signal: every link carries it")
        if len(out) > 1:
            raise SchemaError(f"{where}: an option travels in one CAN signal")
        if out and out[0]["signal"] != f["name"]:
            raise SchemaError(f"{where}: an option's signal has the option's name")
        if out:
            _check_option_fits(f, out[0], where)
    return out


def _wire_range(f: dict) -> tuple[int, int]:
    if f["type"] == "bool":
        return 0, 1
    lo, hi = f["range"]
    if f["type"] == "q20":
        return round(lo * Q20), round(hi * Q20)
    return lo, hi


def _check_option_fits(f: dict, sig: dict, where: str) -> None:
    lo, hi = _wire_range(f)
    bits = sig["bits"]
    smin, smax = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if sig["signed"] else (0, (1 << bits) - 1)
    if not (smin <= lo and hi <= smax):
        raise SchemaError(f"{where}: its range does not fit {bits} {'signed ' if sig['signed'] else ''}bits")


def load(path: str) -> list[dict]:
    return load_all(path)[0]


def load_all(path: str) -> tuple[list[dict], list[dict]]:
    """The run fields and the plant's parameters."""
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SchemaError(f"{path}: {exc}") from None
    fields = doc.get("field")
    if set(doc) - {"field", "plant"} or not isinstance(fields, list) or not fields:
        raise SchemaError(f"{path}: expected [[field]] and [[plant]] tables and nothing else")
    names, members = set(), set()
    for i, f in enumerate(fields):
        where = f"{path}: field[{i}]"
        if not isinstance(f, dict):
            raise SchemaError(f"{where}: a table")
        _check_field(f, where)
        f["can_signals"] = _check_can(f, f"{where} ({f['name']})")
        if f["name"] in names or f.get("c") in members:
            raise SchemaError(f"{where}: {f['name']} is declared twice")
        names.add(f["name"])
        members.add(f.get("c", f["name"]))
    plant = doc.get("plant", [])
    if not isinstance(plant, list):
        raise SchemaError(f"{path}: plant: expected [[plant]] tables")
    seen = set()
    for i, p in enumerate(plant):
        where = f"{path}: plant[{i}]"
        if not isinstance(p, dict):
            raise SchemaError(f"{where}: a table")
        _check_param(p, where)
        if p["name"] in seen:
            raise SchemaError(f"{where}: {p['name']} is declared twice")
        seen.add(p["name"])
    return fields, plant


# --- the plant's parameters --------------------------------------------------------------

PARAM_TYPES = ("real", "integer", "flag", "vector3", "seed")
PARAM_CHECKS = ("positive", "non_negative", "at_least_one", "any")
ROBOT_CHECKS = ("positive", "non_negative", "any", "positive_integer")
PARAM_KEYS = {"name", "type", "default", "check", "doc", "range", "unit", "robot", "set", "vary"}
# the checks that the plant applies to each type
CHECKS_OF = {
    "real": ("positive", "non_negative", "any"),
    "vector3": ("non_negative", "any"),
    "integer": ("at_least_one",),
    "flag": ("any",),
    "seed": ("any",),
}


def _check_param(p: dict, where: str) -> None:
    _check_entry(p, where, PARAM_KEYS, ("name", "type", "check", "doc"))
    t = p["type"]
    if t not in PARAM_TYPES:
        raise SchemaError(f"{where}: type must be one of {', '.join(PARAM_TYPES)}")
    if p["check"] not in CHECKS_OF[t]:
        raise SchemaError(f"{where}: a {t}'s check is one of {', '.join(CHECKS_OF[t])}")
    d = p.get("default")
    ok = {
        "real": _is_num(d),
        "integer": _is_int(d) and -(2**31) < d < 2**31,
        "flag": d in (0, 1) and _is_int(d),
        "vector3": isinstance(d, list) and len(d) == 3 and all(_is_num(v) for v in d),
        "seed": _is_int(d) and 0 <= d < 2**64,
    }[t]
    if not ok:
        raise SchemaError(f"{where}: default is no {t}")
    rng = p.get("range")
    if rng is not None and not (
        isinstance(rng, list) and len(rng) == 2 and all(_is_num(v) for v in rng) and rng[0] <= rng[1]
    ):
        raise SchemaError(f"{where}: range must be [lo, hi] with lo <= hi")
    if rng is not None and _violates(p["check"], rng[0]):
        raise SchemaError(f"{where}: its range reaches values the plant refuses ({p['check']})")
    for key in ("set", "vary"):
        if key in p and not isinstance(p[key], bool):
            raise SchemaError(f"{where}: {key} must be true or false")
        if p.get(key) and rng is None:
            raise SchemaError(f"{where}: {key} = true needs the range a value is checked against")
    robot = p.get("robot")
    if robot is not None and not (
        isinstance(robot, dict)
        and set(robot) == {"key", "check"}
        and isinstance(robot["key"], str)
        and re.match(r"^[a-z_]+\.[a-z0-9_]+$", robot["key"])
        and robot["check"] in ROBOT_CHECKS
    ):
        raise SchemaError(f"{where}: robot is {{ key = \"table.key\", check = one of {', '.join(ROBOT_CHECKS)} }}")
    if robot is not None and rng is None:
        raise SchemaError(f"{where}: a robot file's value needs its range")


def _violates(check: str, low) -> bool:
    return {"positive": low <= 0, "non_negative": low < 0, "at_least_one": low < 1}.get(check, False)


def _cpp_number(v) -> str:
    return repr(float(v)) if isinstance(v, float) else str(v)


def plant_header(params, source: str) -> str:
    """The plant's Params struct with its defaults, and PLANT_PARAMS(X): X(kind, name, check)
    for its --set setters and its own checks (hil/plant/src/params.cpp)."""
    cpp = {"real": "double", "integer": "int", "flag": "bool", "vector3": "std::array<double, 3>",
           "seed": "std::uint64_t"}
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
    lines += ["};", "", "} // namespace plant", "", "// X(type, name, check) for every parameter, in the order above."]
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


def options(fields) -> list[dict]:
    return [f for f in fields if f["kind"] == "option"]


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
                out.append(f' SG_ {s["signal"]} : {s["start"]}|{s["bits"]}@1{sign} (1,0) '
                           f'[{lo}|{hi}] "{s["unit"]}" CONTROLLER')
            continue
        out.append(line)
    for fr in CONFIG_FRAMES:
        if fr not in ids:
            raise SchemaError(f"{where}: the template has no frame {fr}")
    comments = [f'CM_ SG_ {ids[s["frame"]]} {s["signal"]} "{_dbc_text(f, s)}";'
                for f in fields for s in f["can_signals"]]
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
    lo, hi = _wire_range(f)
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
    lines += ["} ot_run_options_wire_t;", "", "/* As the application holds them: validated. */",
              "typedef struct {"]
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
    same = " && ".join(f"(a->{f['name']} == b->{f['name']})" for f in opts) or "(a->unused == b->unused)"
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
    body = " ".join(f"(w)->{f['name']} = (int32_t)(m)->{f['name']};" if f["type"] != "q20"
                    else f"(w)->{f['name']} = to_q20((m)->{f['name']});" for f in opts)
    lines += [f"#define OT_RUN_OPTIONS_FROM_LCM(w, m, to_q20) do {{ {body} }} while (0)", ""]
    for fr in CONFIG_FRAMES:
        mine = [f for f in opts for s in f["can_signals"] if s["frame"] == fr]
        body = " ".join(f"(w)->{f['name']} = (int32_t)(m)->{f['name']};" for f in mine)
        lines.append(f"/* The options that {fr} carries, from cantools' unpacked struct. */")
        lines.append(f"#define OT_RUN_OPTIONS_FROM_{fr}(w, m) do {{ {body} }} while (0)")
    lines += ["", "/* For the tests: each option at a value other than its default, set in the frame that",
              " * carries it, and the check that a record holds them all. */",
              f"#define OT_RUN_OPTIONS_COUNT {len(opts)}u"]
    for fr in CONFIG_FRAMES:
        mine = [f for f in opts for s in f["can_signals"] if s["frame"] == fr]
        body = " ".join(f"(m)->{f['name']} = {_sample(f)};" for f in mine)
        lines.append(f"#define OT_RUN_OPTIONS_SAMPLE_{fr}(m) do {{ {body} }} while (0)")
    check = " && ".join(f"((w)->{f['name']} == {_sample(f)})" for f in opts) or "1"
    lines += [f"#define OT_RUN_OPTIONS_SAMPLE_IS(w) ({check})", "", "#endif /* OT_RUN_FIELDS_H */", ""]
    return "\n".join(lines)


def _sample(f: dict) -> str:
    """A wire value other than the default: the end of the range farthest from it."""
    if f["type"] == "bool":
        return "0" if f["default"] else "1"
    lo, hi = _wire_range(f)
    d = f["default"] if f["type"] == "int" else round(f["default"] * Q20)
    v = lo if abs(d - lo) > abs(hi - d) else hi
    return f"({v})" if v < 0 else str(v)


# --- docs --------------------------------------------------------------------------------


def _doc_carriers(f: dict) -> str:
    can = ", ".join(f"{s['frame']}.{s['signal']} {s['start']}\\|{s['bits']}{' signed' if s['signed'] else ''}"
                    + (f" {s['unit']}" if s["unit"] else "") for s in f["can_signals"]) or "—"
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
                    print(f"{args.doc}: its table of run fields is stale; run `make docs`", file=sys.stderr)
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
