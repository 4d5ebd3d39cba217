"""Every subcommand against hostile input: /dev/zero, a FIFO with no writer, a directory, an
empty file, random and non-UTF-8 bytes, nesting 20,000 deep, and huge or non-finite numbers
(1e308, 1e300, inf, nan, -0, 2^63) in the values of robot, scenario and campaign files and in
the numeric flags. Each case runs the command as a process from an empty directory, within
TIMEOUT_S, and must end as the command's error boundary (host/omnitrack/cli.py) promises:

- by exiting, not by a signal, with status 1, 2 or 3;
- with no "Traceback" on stderr, and every stderr line a "warning: " line or the one
  "error: " line; a log tool that read a log up to a cut (status 3) reports what it read and
  may end on its warning instead (STATUS_3_WARNS);
- having written nothing: the directory it ran in stays empty and its inputs are unchanged.

Every subcommand of cli.build_parser() must have cases here or be listed in NO_INPUT with why,
so that a new one fails test_the_table_covers_every_subcommand until it has. Each process costs
about 1.5 s of CPU in imports alone, so the table takes each reader's kinds of input once
rather than every combination; the selected cases run two at a time, in one module fixture.
KNOWN names the cases that fail for a cause that its owner is fixing: each is expected to fail,
strictly, until the fix lands.
"""

import argparse
import dataclasses
import os
import random
import signal
import stat
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from omnitrack import cli

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 60.0  # a refusal takes a few seconds of imports; a hang is what this bounds
WORKERS = 2
DEPTH = 20_000

# Subcommands that take no input file or value, and why: none today.
NO_INPUT: dict[tuple[str, ...], str] = {}
# Case id: "<owner's file>: <cause>".
KNOWN: dict[str, str] = {}
# The log tools, whose read up to a cut exits 3 with a warning and no error line.
STATUS_3_WARNS = {("log", c) for c in ("info", "metrics", "plot", "export", "compare")}


class _Special:
    def __init__(self, name: str):
        self.name = name

    def __repr__(self):
        return self.name


FIFO = _Special("FIFO")  # with no writer: a blocking open of it never returns
RUNS_TABLE = _Special("RUNS_TABLE")  # a valid runs.parquet, of no runs
ZERO = "/dev/zero"  # given as is: a device that reads without end
RANDOM = random.Random(20261223).randbytes(4096)
DEEP_TOML = ("x = " + "[" * DEPTH + "]" * DEPTH + "\n").encode()
DEEP_JSON = ("[" * DEPTH + "]" * DEPTH).encode()
NON_UTF8 = b'[robot]\nname = "\xff\xfe\x80"\n'
HUGE_INT = "1" + "0" * 5000  # past Python's 4300-digit limit for int()
TWO_63 = str(2**63)

# Where a case puts a file: "@IN/name" in its argv and in its input texts is that input's path.
FILE_KINDS: dict[str, object] = {
    "devzero": ZERO,
    "fifo": FIFO,
    "dir": {},
    "empty": b"",
    "random": RANDOM,
    "deep": DEEP_TOML,
    "non-utf8": NON_UTF8,
}


def _sub(text: str, old: str, new: str) -> str:
    assert old in text, f"{old!r} is no longer in the shipped file: update the table"
    return text.replace(old, new, 1)


ROBOT = (ROOT / "gains" / "paper_robot.toml").read_text()
SCENARIO = _sub(
    (ROOT / "hil" / "scenarios" / "circle.toml").read_text(),
    'robot = "gains/paper_robot.toml"',
    f'robot = "{ROOT}/gains/paper_robot.toml"',
)
CAMPAIGN = _sub(
    (ROOT / "hil" / "campaigns" / "smoke.toml").read_text(),
    'scenarios = ["hil/scenarios/circle.toml"]',
    f'scenarios = ["{ROOT}/hil/scenarios/circle.toml"]',
)


def _with(old: str, new: str):
    return lambda text: _sub(text, old, new)


def _appended(extra: str):
    return lambda text: text + "\n" + extra


ROBOT_VALUES = {
    "1e308": _with("mass_kg = 40.0", "mass_kg = 1e308"),
    "1e300": _with("r_weight = [1.24, 1.24, 0.84]", "r_weight = [1e300, 1.24, 0.84]"),
    "inf": _with("supply_voltage_v = 12.0", "supply_voltage_v = inf"),
    "nan": _with("gamma = 1.0", "gamma = nan"),
    "-0": _with("mass_kg = 40.0", "mass_kg = -0.0"),
    "2^63": _with("counts_per_rev = 8192", f"counts_per_rev = {TWO_63}"),
    "5000-digits": _with("counts_per_rev = 8192", f"counts_per_rev = {HUGE_INT}"),
}
_DROP = (
    'kind = "drop"\np = 0.3\nexpect = "recover"\nrecover_within_s = 3.5\nrecover_error_m = 0.005\n'
)
SCENARIO_VALUES = {
    "duration-1e308": _with("duration_s = 60.0", "duration_s = 1e308"),
    "u-limit-1e300": _with("u_limit = 1.0 ", "u_limit = 1e300 "),
    "u-limit--0": _with("u_limit = 1.0 ", "u_limit = -0.0 "),
    "start-pose-nan": _with("start_pose = [0.0, 0.0, 0.0]", "start_pose = [nan, 0.0, 0.0]"),
    "seed-2^63": _with("seed = 1", f"seed = {TWO_63}"),
    "plant-mass-1e308": lambda text: (
        _sub(text, 'default_plant = "changed"', 'default_plant = "huge"')
        + "\n[plants.huge]\nmass_kg = 1e308\n"
    ),
    "fault-window-1e308": _appended(f"[[faults]]\n{_DROP}start_s = 1.0\nduration_s = 1e308\n"),
    "failsafe-2^63": _appended(f"[failsafe]\nlink_timeout_ms = {TWO_63}\n"),
}
CAMPAIGN_VALUES = {
    "duration-1e308": _with("duration_s = 2.0", "duration_s = 1e308"),
    "high-1e300": _with("high = 40.0", "high = 1e300"),
    "timeout--0": _with("timeout_s = 60.0", "timeout_s = -0.0"),
    "mean-nan": _with("mean = 0.76", "mean = nan"),
    "runs-2^63": _with("runs = 10", f"runs = {TWO_63}"),
    "design-fifo": _with('plant = "changed"', 'plant = "changed"\ndesign = "@IN/fifo.toml"'),
    "scenario-fifo": _with(
        f'scenarios = ["{ROOT}/hil/scenarios/circle.toml"]', 'scenarios = ["@IN/fifo.toml"]'
    ),
}
# A flag's value as a case's name.
LABELS = {TWO_63: "2^63", HUGE_INT: "5000-digits"}


@dataclasses.dataclass(frozen=True)
class Case:
    id: str
    command: tuple[str, ...]  # the subcommand, e.g. ("gains", "build")
    target: str  # the dest of the argument the case attacks
    argv: tuple[str, ...]
    inputs: tuple[tuple[str, object], ...] = ()  # name, then bytes, str, FIFO, ZERO or a dir


CASES: list = []


def case(command: str, target: str, label: str, argv, **inputs):
    words = tuple(command.split())
    c = Case(
        f"{'-'.join(words)}-{target}-{label}".replace("_", "-"),
        words,
        target,
        (*words, *argv),
        tuple(inputs.items()),
    )
    known = KNOWN.get(c.id)
    marks = [pytest.mark.xfail(strict=True, reason=known)] if known else []
    CASES.append(pytest.param(c, id=c.id, marks=marks))


def file_cases(command, target, argv, name, kinds=tuple(FILE_KINDS), **inputs):
    """One case per kind of hostile file at `name` (an input file the argv names as @IN/name)."""
    for kind in kinds:
        case(command, target, kind, argv, **{name: FILE_KINDS[kind]}, **inputs)


def value_cases(command, target, argv, name, text, changes, **inputs):
    for label, change in changes.items():
        case(command, target, label, argv, **{name: change(text)}, **inputs)


def flag_cases(command, target, base, flag, values, **inputs):
    for value in values:
        case(command, target, LABELS.get(value, value), [*base, flag, value], **inputs)


# gains: the robot file is read by design/robot.py, every value checked there
PAPER = str(ROOT / "gains" / "paper_robot.toml")
BUILD = ["@IN/robot.toml", "-o", "out.h", "--report", "report.json"]
file_cases("gains build", "robot", BUILD, "robot.toml")
value_cases("gains build", "robot", BUILD, "robot.toml", ROBOT, ROBOT_VALUES)
file_cases("gains check", "header", [PAPER, "@IN/h.h"], "h.h", ("devzero", "fifo"))
TUNE = [PAPER, "--uncertainty", str(ROOT / "hil" / "campaigns" / "tune-box.toml"), "--out", "out"]
case(
    "gains tune",
    "uncertainty",
    "fifo",
    [*TUNE[:2], "@IN/box.toml", *TUNE[3:]],
    **{"box.toml": FIFO},
)
flag_cases("gains tune", "r_scales", TUNE, "--r-scales", ("nan",))
flag_cases("gains tune", "draws", TUNE, "--draws", (TWO_63,))

# hil: the scenario file is read by hil/scenario.py, its faults by hil/faults.py
RUN = ["@IN/s.toml", "--out", "out", "--quiet"]
RUN_OK = [str(ROOT / "hil" / "scenarios" / "circle.toml"), "--out", "out", "--quiet"]
file_cases("hil run", "scenario", RUN, "s.toml")
value_cases("hil run", "scenario", RUN, "s.toml", SCENARIO, SCENARIO_VALUES)
for dest, flag, value in (
    ("duration", "--duration", "1e308"),
    ("start_pose", "--start-pose", "1e308,0,0"),
    ("overrides", "--set", "mass_kg=1e308"),
    ("seed", "--seed", TWO_63),
):
    flag_cases("hil run", dest, RUN_OK, flag, (value,))
case("hil run", "firmware", "fifo", [*RUN_OK, "--firmware", "@IN/fw"], fw=FIFO)
case("hil run", "design", "fifo", [*RUN_OK, "--design", "@IN/robot.toml"], **{"robot.toml": FIFO})
case("hil run", "plan", "fifo", [*RUN_OK, "--plan", "@IN/p"], p={"plan.json": FIFO})
case("hil run", "plan", "deep", [*RUN_OK, "--plan", "@IN/p"], p={"plan.json": DEEP_JSON})
case("hil run", "plan", "random", [*RUN_OK, "--plan", "@IN/p"], p={"plan.json": RANDOM})
T5 = ["--out", "out", "--quiet"]
case("hil table5", "scenarios", "file", [*T5, "--scenarios", "@IN/sc"], sc=RANDOM)
both = {"rose-paper.toml": FIFO, "astroid-paper.toml": FIFO}
case("hil table5", "scenarios", "files-fifo", [*T5, "--scenarios", "@IN/sc"], sc=both)
case("hil table5", "firmware", "fifo", [*T5, "--firmware", "@IN/fw"], fw=FIFO)
flag_cases("hil table5", "jobs", T5, "--jobs", (TWO_63,))

# path plan: the scenario as hil run reads it, the robot file as gains build does, the box as a
# campaign file
PLAN = ["@IN/s.toml", "--out", "out", "--grid", "300"]
PLAN_OK = [str(ROOT / "hil" / "scenarios" / "circle.toml"), "--out", "out", "--grid", "300"]
file_cases("path plan", "scenario", PLAN, "s.toml")
file_cases("path plan", "robot", [*PLAN_OK, "--robot", "@IN/robot.toml"], "robot.toml")
file_cases(
    "path plan", "uncertainty", [*PLAN_OK, "--uncertainty", "@IN/box.toml"], "box.toml",
    ("fifo", "devzero", "deep"),
)  # fmt: skip
flag_cases("path plan", "headroom", PLAN_OK, "--headroom", ("nan", "1e308"))
flag_cases("path plan", "rate_max", PLAN_OK, "--rate-max", ("nan", "-1"))
flag_cases("path plan", "grid", PLAN_OK, "--grid", (TWO_63,))
flag_cases(
    "path plan", "duration", [*PLAN_OK, "--objective", "energy"], "--duration", ("1e308", "nan")
)
flag_cases("path plan", "plant", PLAN_OK, "--plant", ("no-such-plant",))

# identify: the log through logs/lcmlog.py, the robot file as gains build reads it
IDENTIFY = ["@IN/run.lcmlog", "--robot", PAPER, "-o", "out.toml"]
file_cases("identify", "run", IDENTIFY, "run.lcmlog", ("devzero", "fifo", "dir", "empty", "random"))
file_cases(
    "identify", "robot", ["@IN/x.lcmlog", "--robot", "@IN/robot.toml", "-o", "out.toml"],
    "robot.toml", ("fifo", "random", "deep"), **{"x.lcmlog": RANDOM},
)  # fmt: skip
case(
    "identify",
    "output",
    "not-toml",
    ["@IN/x.lcmlog", "--robot", PAPER, "-o", "out.txt"],
    **{"x.lcmlog": RANDOM},
)

# campaign: the campaign file is read by campaign/spec.py, runs.parquet by campaign/engine.py
CAMP = ["@IN/c.toml", "--out", "out", "--quiet", "--runs", "1", "--workers", "1"]
file_cases("campaign run", "campaign", CAMP, "c.toml", ("fifo", "empty", "deep", "non-utf8"))
value_cases(
    "campaign run", "campaign", CAMP, "c.toml", CAMPAIGN, CAMPAIGN_VALUES, **{"fifo.toml": FIFO}
)
SMOKE = [str(ROOT / "hil" / "campaigns" / "smoke.toml"), "--out", "out", "--quiet"]
flag_cases("campaign run", "workers", SMOKE, "--workers", (TWO_63,))
case("campaign summary", "dir", "fifo", ["@IN/d"], d=FIFO)
for label, files in {
    "runs-fifo": {"runs.parquet": FIFO},
    "runs-random": {"runs.parquet": RANDOM},
    "summary-deep": {"runs.parquet": RUNS_TABLE, "summary.json": DEEP_JSON},
    "summary-limits-nan": {
        "runs.parquet": RUNS_TABLE,
        "summary.json": b'{"campaign": {"limits": {"mean_position_error_m": NaN}}}',
    },
}.items():
    case("campaign summary", "dir", label, ["@IN/d", "--plots"], d=files)

# log: LCM logs through logs/reader.py, CAN logs (by their suffix) through logs/can_log.py
LOG_KINDS = {
    "devzero": ("log.lcmlog", ZERO),
    "fifo": ("log.lcmlog", FIFO),
    "dir": ("log.lcmlog", {}),
    "empty": ("log.lcmlog", b""),
    "random": ("log.lcmlog", RANDOM),
    "random-candump": ("log.log", RANDOM),
    "non-utf8-candump": ("log.log", b"(0.000000) can0 021#00\xff\xfe\n" * 4),
    "random-asc": ("log.asc", RANDOM),
    "random-blf": ("log.blf", RANDOM),
    "fifo-candump": ("log.log", FIFO),
}


def log_cases(command, argv, kinds):
    for kind in kinds:
        name, spec = LOG_KINDS[kind]
        words = [w.replace("@LOG", f"@IN/{name}") for w in argv]
        case(command, "logs" if command.endswith("compare") else "log", kind, words, **{name: spec})


INFO_KINDS = ("devzero", "fifo", "dir", "empty", "random", "non-utf8-candump", "random-asc")
log_cases("log info", ["@LOG"], (*INFO_KINDS, "random-blf"))
log_cases("log metrics", ["@LOG"], ("random-candump",))
log_cases("log plot", ["@LOG", "-o", "out.png"], ("fifo",))
log_cases("log export", ["@LOG", "-o", "out"], ("random-candump",))
log_cases("log export", ["@LOG", "--format", "mcap", "-o", "out.mcap"], ("fifo-candump", "random"))
log_cases("log compare", ["@LOG", "@LOG", "-o", "out.png"], ("fifo",))
LOG = {"x.lcmlog": RANDOM}
case(
    "log metrics",
    "design",
    "fifo",
    ["@IN/x.lcmlog", "--design", "@IN/r.toml"],
    **LOG,
    **{"r.toml": FIFO},
)
case("log plot", "t0", "nan", ["@IN/x.lcmlog", "-o", "out.png", "--t0", "nan"], **LOG)

# can: bridge needs a bus, so its cases are the refusals before and at opening one
flag_cases("can busload", "loop_hz", [], "--loop-hz", ("1e308",))
flag_cases("can busload", "bitrate", [], "--bitrate", (TWO_63,))
BRIDGE = ["--can-interface", "slcan", "--duration", "1", "--can-channel"]
for label, channel in {
    "refused-port": "socket://127.0.0.1:1",
    "not-local": "socket://192.0.2.1:5",
    "devzero": ZERO,
}.items():
    case("can bridge", "can_channel", label, [*BRIDGE, channel])
flag_cases("can bridge", "node", [*BRIDGE, "socket://127.0.0.1:1"], "--node", (TWO_63,))
flag_cases("can dbc", "node", ["-o", "out.dbc"], "--node", ("nan", HUGE_INT))


# what runs and how it is judged


@dataclasses.dataclass
class Outcome:
    returncode: int | None  # None: killed at TIMEOUT_S
    stdout: str
    stderr: str
    seconds: float
    left: list  # what the case's directory holds after the run
    changed: bool  # whether its inputs changed


def _make(path: Path, spec, runs_table: bytes) -> None:
    if spec is FIFO:
        os.mkfifo(path)
    elif isinstance(spec, dict):
        path.mkdir()
        for name, inner in spec.items():
            if inner is ZERO:
                (path / name).symlink_to(ZERO)
            else:
                _make(path / name, inner, runs_table)
    elif spec is RUNS_TABLE:
        path.write_bytes(runs_table)
    else:
        path.write_bytes(spec if isinstance(spec, bytes) else str(spec).encode())


def _runs_table() -> bytes:
    """A runs.parquet of no runs, beside which summary.json is what a case attacks."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = io.BytesIO()
    pq.write_table(pa.table({"run_id": pa.array([], pa.string())}), sink)
    return sink.getvalue()


def _snapshot(top: Path) -> list:
    found = []
    for dirpath, dirnames, filenames in os.walk(top):
        for name in sorted(dirnames + filenames):
            st = os.lstat(Path(dirpath) / name)
            found.append(
                (str(Path(dirpath, name).relative_to(top)), stat.S_IFMT(st.st_mode), st.st_size)
            )
    return sorted(found)


def _expand(word: str, inputs: Path, zero_names: set) -> str:
    for name in zero_names:
        word = word.replace(f"@IN/{name}", ZERO)
    return word.replace("@IN/", f"{inputs}/")


def run_case(c: Case, top: Path, runs_table: bytes) -> Outcome:
    inputs, cwd = top / "in", top / "cwd"
    inputs.mkdir(parents=True)
    cwd.mkdir()
    zero_names = {name for name, spec in c.inputs if spec is ZERO}
    for name, spec in c.inputs:
        if spec is not ZERO:
            if isinstance(spec, str):
                spec = _expand(spec, inputs, zero_names)
            _make(inputs / name, spec, runs_table)
    before = _snapshot(inputs)
    argv = [_expand(w, inputs, zero_names) for w in c.argv]
    start = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "omnitrack", *argv],
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        errors="replace",
        start_new_session=True,  # its own group: a timeout ends whatever it started
    )
    try:
        out, err = proc.communicate(timeout=TIMEOUT_S)
        code: int | None = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        code = None
    _end_group(proc.pid)
    return Outcome(
        code, out, err, time.monotonic() - start, _snapshot(cwd), _snapshot(inputs) != before
    )


def _end_group(pgid: int) -> None:
    """Ends what the case's process left in its group (a plant, a worker), so that one case's
    processes never load the next."""
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


@pytest.fixture(scope="module")
def outcomes(request, tmp_path_factory):
    """Every selected case of test_a_hostile_input, run WORKERS at a time."""
    wanted = [
        item.callspec.params["c"]
        for item in request.session.items
        if item.module is request.module
        and getattr(item, "originalname", "") == "test_a_hostile_input"
    ]
    base = tmp_path_factory.mktemp("hostile")
    runs_table = _runs_table()
    with ThreadPoolExecutor(WORKERS) as pool:
        results = pool.map(lambda c: run_case(c, base / c.id, runs_table), wanted)
        return {c.id: r for c, r in zip(wanted, results)}


@pytest.mark.parametrize("c", CASES)
def test_a_hostile_input(c, outcomes):
    o = outcomes[c.id]
    shown = f"omnitrack {' '.join(c.argv)}\nstatus {o.returncode}\nstderr:\n{o.stderr[-3000:]}"
    assert o.returncode is not None, f"still running after {TIMEOUT_S:g} s\n{shown}"
    assert o.returncode >= 0, f"killed by signal {-o.returncode}\n{shown}"
    assert "Traceback" not in o.stderr, shown
    assert o.returncode in (1, 2, 3), shown
    lines = o.stderr.splitlines()
    assert all(ln.startswith(("error: ", "warning: ")) for ln in lines), shown
    errors = [ln for ln in lines if ln.startswith("error: ")]
    warned_cut = o.returncode == 3 and c.command in STATUS_3_WARNS and not errors and lines
    assert len(errors) == 1 or warned_cut, shown
    assert o.left == [], f"left behind: {o.left}\n{shown}"
    assert not o.changed, f"its inputs changed\n{shown}"


def _leaves(parser: argparse.ArgumentParser, words=()):
    """(subcommand words, its parser) for every subcommand that runs."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield words, parser
        return
    for name, sub in subs[0].choices.items():
        yield from _leaves(sub, (*words, name))


def test_the_table_covers_every_subcommand():
    cases = [p.values[0] for p in CASES]
    leaves = dict(_leaves(cli.build_parser()))
    covered = {c.command for c in cases}
    missing = sorted(" ".join(w) for w in leaves if w not in covered and w not in NO_INPUT)
    assert not missing, (
        f"subcommands with no case in the hostile-input table: {missing} (add cases, or list "
        "them in NO_INPUT with why they take no input)"
    )
    assert not set(NO_INPUT) - set(leaves), "NO_INPUT names a subcommand that is gone"
    assert covered <= set(leaves), "a case names a subcommand that is gone"
    for words, parser in leaves.items():
        dests = {a.dest for a in parser._actions}
        for c in cases:
            if c.command == words:
                assert c.target in dests, f"{c.id}: {' '.join(words)} has no argument {c.target}"
    assert len({c.id for c in cases}) == len(cases), "two cases share an id"
    assert not set(KNOWN) - {c.id for c in cases}, "KNOWN names a case that is gone"
