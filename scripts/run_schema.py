"""The run interface's schema, hil/msg/run.toml, read and checked: its run fields ([[field]])
and the true plant's parameters ([[plant]]). A schema the generators cannot honour is one
SchemaError naming the entry and the cause (scripts/gen_run_fields.py writes every carrier)."""

import os
import re
import sys
import tomllib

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
KEYS = {
    "name",
    "kind",
    "type",
    "doc",
    "unit",
    "range",
    "default",
    "c",
    "can",
    "scenario",
    "cli",
    "campaign",
    "log",
}
CAN_KEYS = {"frame", "signal", "start", "bits", "signed", "unit"}
CONFIG_FRAMES = ("CONFIG_A", "CONFIG_B", "CONFIG_C", "CONFIG_D")
# Q11.20's fraction bits, from protocol.toml's [format] beside this schema's home
PROTOCOL = os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "hil", "msg", "protocol.toml"
)


def _q20() -> int:
    try:
        with open(PROTOCOL, "rb") as fh:
            bits = tomllib.load(fh)["format"]["q20"]
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError) as exc:
        print(f"error: {PROTOCOL}: no format.q20 ({exc})", file=sys.stderr)
        sys.exit(2)
    return 1 << bits


Q20 = _q20()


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


def _check_range(entry: dict, where: str):
    """The entry's range, [lo, hi] with lo <= hi, or None; SchemaError for another value."""
    rng = entry.get("range")
    if rng is not None and not (
        isinstance(rng, list)
        and len(rng) == 2
        and all(_is_num(v) for v in rng)
        and rng[0] <= rng[1]
    ):
        raise SchemaError(f"{where}: range must be [lo, hi] with lo <= hi")
    return rng


def _check_field(f: dict, where: str) -> None:
    _check_entry(f, where, KEYS, ("name", "kind", "type", "doc"))
    if f["kind"] not in KINDS:
        raise SchemaError(f"{where}: kind must be one of {', '.join(KINDS)}")
    if f["type"] not in TYPES:
        raise SchemaError(f"{where}: type must be one of {', '.join(TYPES)}")
    _check_range(f, where)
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
        out.append(
            {
                "frame": s["frame"],
                "signal": sig,
                "start": start,
                "bits": bits,
                "signed": signed,
                "unit": s.get("unit", ""),
            }
        )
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


def wire_range(f: dict) -> tuple[int, int]:
    if f["type"] == "bool":
        return 0, 1
    lo, hi = f["range"]
    if f["type"] == "q20":
        return round(lo * Q20), round(hi * Q20)
    return lo, hi


def _check_option_fits(f: dict, sig: dict, where: str) -> None:
    lo, hi = wire_range(f)
    bits = sig["bits"]
    smin, smax = (
        (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if sig["signed"] else (0, (1 << bits) - 1)
    )
    if not (smin <= lo and hi <= smax):
        raise SchemaError(
            f"{where}: its range does not fit {bits} {'signed ' if sig['signed'] else ''}bits"
        )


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
    rng = _check_range(p, where)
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
        raise SchemaError(
            f'{where}: robot is {{ key = "table.key", check = one of {", ".join(ROBOT_CHECKS)} }}'
        )
    if robot is not None and rng is None:
        raise SchemaError(f"{where}: a robot file's value needs its range")


def _violates(check: str, low) -> bool:
    return {"positive": low <= 0, "non_negative": low < 0, "at_least_one": low < 1}.get(
        check, False
    )


def options(fields) -> list[dict]:
    return [f for f in fields if f["kind"] == "option"]
