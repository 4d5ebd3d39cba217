"""The run options of the run interface, hil/msg/run.toml: each one's validator, its keys in a
scenario file and a campaign, its command-line option, and its value on LCM and on CAN.

The build generates the other carriers from the same file (scripts/gen_run_fields.py); this
module reads it as it stands, so the commands that need no build (the gain design) have it too.
Code that means an option reads it by name from a run's options, a {name: value} dict.
"""

import argparse
import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from omnitrack import project, tomlfile
from omnitrack.design.formats import Q20
from omnitrack.errors import InputError

SCHEMA = project.path("hil", "msg", "run.toml")
TYPES = ("bool", "int", "q20")


@dataclasses.dataclass(frozen=True)
class Option:
    name: str
    type: str  # bool | int | q20
    default: Any
    doc: str
    range: tuple[float, float] | None = None  # inclusive; None for a bool
    unit: str = ""
    scenario: tuple[str, str] | None = None  # (table, key) in a scenario file
    cli: str | None = None  # --cli (and --no-cli for a bool)
    campaign: bool = False  # a campaign may set it
    log: bool = False  # bench_info_t records it
    can_frame: str = ""  # the CONFIG_* frame whose signal `name` carries it

    def check(self, value, where: str):
        """The value, validated: one InputError naming `where` for anything else."""
        if self.type == "bool":
            if not isinstance(value, bool):
                raise InputError(f"{where}: must be true or false, got {value!r}")
            return value
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if self.type == "int" and not (number and float(value).is_integer()):
            raise InputError(f"{where}: must be an integer, got {value!r}")
        if not (number and math.isfinite(value)):
            raise InputError(f"{where}: must be a finite number, got {value!r}")
        assert self.range is not None
        lo, hi = self.range
        if not lo <= value <= hi:
            unit = f" {self.unit}" if self.unit else ""
            raise InputError(f"{where}: must lie in [{lo:g}, {hi:g}]{unit}, got {value!r}")
        return int(value) if self.type == "int" else float(value)

    def wire(self, value) -> int:
        """The integer a CAN signal carries (bools 0/1, Q11.20 for q20)."""
        if self.type == "q20":
            return round(value * Q20)
        return int(value)

    def lcm(self, value):
        """The value an LCM field carries (int8/int32, or the double for q20)."""
        return float(value) if self.type == "q20" else int(value)

    def from_lcm(self, raw):
        return bool(raw) if self.type == "bool" else raw


def _option(f: dict, where: str) -> Option:
    try:
        scenario = f.get("scenario")
        table = tuple(scenario.split(".", 1)) if scenario else None
        rng = f.get("range")
        can = f["can"][0]
        return Option(
            name=f["name"],
            type=f["type"],
            default=f["default"],
            doc=f["doc"],
            range=(rng[0], rng[1]) if rng is not None else None,
            unit=f.get("unit", ""),
            scenario=table,
            cli=f.get("cli"),
            campaign=bool(f.get("campaign", False)),
            log=bool(f.get("log", False)),
            can_frame=can["frame"],
        )
    except (KeyError, IndexError, TypeError, AttributeError, ValueError) as exc:
        raise InputError(f"{where}: malformed run option ({exc!r})") from None


def _load() -> tuple[Option, ...]:
    doc = tomlfile.load(SCHEMA, "run interface")
    fields = doc.get("field")
    if not isinstance(fields, list):
        raise InputError(f"{SCHEMA}: expected [[field]] tables")
    out = []
    for i, f in enumerate(fields):
        if isinstance(f, dict) and f.get("kind") == "option":
            opt = _option(f, f"{SCHEMA}: field[{i}]")
            if opt.type not in TYPES:
                raise InputError(f"{SCHEMA}: field[{i}]: an option's type is one of {TYPES}")
            out.append(opt)
    return tuple(out)


OPTIONS: tuple[Option, ...] = _load()
BY_NAME: dict[str, Option] = {o.name: o for o in OPTIONS}


def defaults() -> dict[str, Any]:
    return {o.name: o.default for o in OPTIONS}


def scenario_keys(table: str) -> tuple[str, ...]:
    """The keys that options take in a scenario file's `table`."""
    return tuple(o.scenario[1] for o in OPTIONS if o.scenario and o.scenario[0] == table)


def from_scenario(data: Mapping, path) -> dict[str, Any]:
    """Every option's value for a scenario file's tables `data`: its own, else the default."""
    out = defaults()
    for o in OPTIONS:
        if o.scenario is None:
            continue
        table, key = o.scenario
        section = data.get(table)
        if isinstance(section, Mapping) and key in section:
            out[o.name] = o.check(section[key], f"{path}: {table}.{key}")
    return out


def check(values: Mapping[str, Any], where: str, allowed=None) -> dict[str, Any]:
    """Options given by name ({name: value}), each validated; an unknown name is refused."""
    allowed = OPTIONS if allowed is None else allowed
    names = {o.name: o for o in allowed}
    out = {}
    for name, value in values.items():
        o = names.get(name)
        if o is None:
            raise InputError(f"{where}: unknown run option {name!r} ({', '.join(names) or 'none'})")
        out[name] = o.check(value, f"{where}.{name}")
    return out


def campaign_options() -> tuple[Option, ...]:
    return tuple(o for o in OPTIONS if o.campaign)


def resolve(scenario_options: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A run's options: the scenario's, with the run's own overrides on top."""
    out = dict(defaults())
    out.update(scenario_options)
    out.update({k: v for k, v in overrides.items() if v is not None})
    return out


def add_arguments(parser: argparse.ArgumentParser, default_note: str, only=None) -> None:
    """The command-line option of every option that has one (of `only`, if given); unset,
    each is None."""
    for o in OPTIONS if only is None else only:
        if o.cli is None:
            continue
        help_text = f"{o.doc} (default: {default_note})"
        dest = "run_option_" + o.name
        if o.type == "bool":
            parser.add_argument(
                f"--{o.cli}",
                dest=dest,
                action=argparse.BooleanOptionalAction,
                default=None,
                help=help_text,
            )
        else:
            parser.add_argument(
                f"--{o.cli}",
                dest=dest,
                type=_number(o),
                default=None,
                metavar="N" if o.type == "int" else "X",
                help=help_text,
            )


def _number(o: Option):
    def parse(text: str):
        try:
            value = int(text) if o.type == "int" else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        try:
            return o.check(value, f"--{o.cli}")
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The options given on the command line (those left unset are not in the dict)."""
    out = {}
    for o in OPTIONS:
        value = getattr(args, "run_option_" + o.name, None)
        if value is not None:
            out[o.name] = value
    return out


def to_argv(values: Mapping[str, Any]) -> list[str]:
    """The command-line options that give these options (the inverse of from_args)."""
    argv = []
    for name, value in values.items():
        o = BY_NAME[name]
        if o.cli is None or value is None:
            continue
        if o.type == "bool":
            argv.append(f"--{o.cli}" if value else f"--no-{o.cli}")
        else:
            argv += [f"--{o.cli}", repr(value)]
    return argv
