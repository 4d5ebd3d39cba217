"""A scenario's injected faults ([[faults]]) and the firmware supervisor's settings ([failsafe]).

Each fault has a kind, a window [start_s, start_s + duration_s) of simulated time, its
parameters, and the outcome it must have: `recover` (the position error is back within
recover_error_m at most recover_within_s after the window ends, and the failsafe never trips)
or `failsafe` (the supervisor trips at most trip_within_ms after the window starts, and the
bridges stay in the safe state). The plant injects every kind but two, which it announces and
the bench carries out: firmware_kill (the bench kills the firmware and restarts it) and
target_fault (the bench sends a PIL image a FAULT_TRIGGER frame, and the image takes a
HardFault: a run that must fail, with that cause) (docs/faults.md).
"""

import dataclasses
import math

from omnitrack.errors import InputError

# kind -> {parameter: (default, low, high)}; the plant takes the same names (--fault).
KINDS: dict[str, dict[str, tuple[float, float, float]]] = {
    "drop": {"p": (1.0, 0.0, 1.0)},
    "delay": {"ms": (5.0, 0.0, 1000.0)},
    "duplicate": {"p": (1.0, 0.0, 1.0)},
    "reorder": {"p": (1.0, 0.0, 1.0)},
    "corrupt": {"p": (1.0, 0.0, 1.0)},
    "cut": {},
    "encoder_stuck": {"wheel": (0, 0, 2)},
    "encoder_glitch": {"wheel": (0, 0, 2), "counts": (20000, -(2**30), 2**30)},
    "encoder_noise": {"wheel": (-1, -1, 2), "sigma": (20.0, 0.0, 1e6)},
    "slip": {"wheel": (0, 0, 2), "grip": (0.2, 0.0, 1.0)},
    "stall": {"wheel": (0, 0, 2)},
    "supply_sag": {"volts": (9.0, 0.0, 48.0)},
    "load_step": {"kg": (20.0, 0.0, 500.0)},
    "firmware_kill": {},
    "target_fault": {},
}
INTEGER_PARAMS = {"wheel", "counts"}
START_MAX_S = 2147.0  # a window's start and length: within 2^31 us, as t0 is
EXPECTS = ("recover", "failsafe")
SAFE_STATES = ("coast", "brake", "hold")


@dataclasses.dataclass(frozen=True)
class Fault:
    kind: str
    start_s: float
    duration_s: float
    params: tuple  # (name, value) pairs, every parameter of the kind
    expect: str
    trip_within_ms: float = 0.0
    recover_within_s: float = 0.0
    recover_error_m: float = 0.0

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    def plant_arg(self) -> str:
        """The plant's --fault value: KIND:START_S:DURATION_S[:key=value,...]."""
        values = ",".join(
            f"{k}={int(v)}" if k in INTEGER_PARAMS else f"{k}={v!r}" for k, v in self.params
        )
        return f"{self.kind}:{self.start_s!r}:{self.duration_s!r}" + (
            f":{values}" if values else ""
        )


@dataclasses.dataclass(frozen=True)
class Failsafe:
    """The supervisor's settings for a run; None leaves the firmware's default."""

    safe_state: str | None = None
    link_timeout_ms: int | None = None
    stall_ms: int | None = None
    track_error_m: float | None = None

    def firmware_args(self) -> list[str]:
        args = []
        if self.safe_state is not None:
            args += ["--safe-state", self.safe_state]
        if self.link_timeout_ms is not None:
            args += ["--link-timeout-ms", str(self.link_timeout_ms)]
        if self.stall_ms is not None:
            args += ["--stall-ms", str(self.stall_ms)]
        if self.track_error_m is not None:
            args += ["--track-error-mm", str(round(self.track_error_m * 1000))]
        return args


def _fail(where: str, why: str):
    raise InputError(f"{where}: {why}")


def _finite(where, value, low=-math.inf, high=math.inf, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(where, f"must be a finite number, got {value!r}")
    if integer and value != int(value):
        _fail(where, f"must be a whole number, got {value!r}")
    if not low <= value <= high:
        _fail(where, f"must lie in [{low:g}, {high:g}], got {value!r}")
    return int(value) if integer else float(value)


def parse_fault(where: str, table) -> Fault:
    if not isinstance(table, dict):
        _fail(where, "must be a table")
    kind = table.get("kind")
    if kind not in KINDS:
        _fail(f"{where}.kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    known = {
        "kind",
        "start_s",
        "duration_s",
        "expect",
        "trip_within_ms",
        "recover_within_s",
        "recover_error_m",
        *KINDS[kind],
    }
    for key in table:
        if key not in known:
            _fail(f"{where}.{key}", f"not a parameter of a {kind} fault")
    start = _finite(f"{where}.start_s", table.get("start_s"), 0.0, START_MAX_S)
    duration = _finite(f"{where}.duration_s", table.get("duration_s", 0.0), 0.0, START_MAX_S)
    params = []
    for name, (default, low, high) in KINDS[kind].items():
        value = _finite(
            f"{where}.{name}", table.get(name, default), low, high, name in INTEGER_PARAMS
        )
        params.append((name, value))
    expect = table.get("expect")
    if expect not in EXPECTS:
        _fail(f"{where}.expect", f"must be one of {', '.join(EXPECTS)}, got {expect!r}")
    if expect == "failsafe":
        if "recover_within_s" in table or "recover_error_m" in table:
            _fail(where, "a failsafe fault states trip_within_ms, not a recovery")
        trip = _finite(f"{where}.trip_within_ms", table.get("trip_within_ms"), 0.0, 1e7)
        return Fault(kind, start, duration, tuple(params), expect, trip_within_ms=trip)
    if "trip_within_ms" in table:
        _fail(where, "a recover fault states recover_within_s and recover_error_m, not a trip")
    within = _finite(f"{where}.recover_within_s", table.get("recover_within_s"), 0.0, 2147.0)
    error = _finite(f"{where}.recover_error_m", table.get("recover_error_m"), 0.0, 100.0)
    if error <= 0:
        _fail(f"{where}.recover_error_m", "must be > 0")
    return Fault(
        kind, start, duration, tuple(params), expect, recover_within_s=within, recover_error_m=error
    )


def parse_faults(path, raw) -> tuple[Fault, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        _fail(f"{path}: faults", "must be an array of tables ([[faults]])")
    faults = tuple(parse_fault(f"{path}: faults[{i}]", t) for i, t in enumerate(raw))
    kills = [f for f in faults if f.kind == "firmware_kill"]
    if len(kills) > 1:
        _fail(f"{path}: faults", "at most one firmware_kill: the restarted firmware stays disarmed")
    return faults


def check_windows(path, faults, run_s: float, period_s: float) -> None:
    """Each fault's window must hold a step of the run: it lasts one control period at least
    (the plant acts at whole periods; a shorter window may hold none), and it starts one period
    before the run's end at the latest. A window the run never reaches would leave its outcome
    unmeasured: refused, naming the run's length `run_s` (the scenario's, or the run's own)."""
    for i, f in enumerate(faults):
        where = f"{path}: faults[{i}]"
        if f.duration_s < period_s:
            _fail(
                f"{where}.duration_s",
                f"must be one control period ({period_s:g} s) at least, got {f.duration_s!r}",
            )
        if f.start_s > run_s - period_s:
            _fail(
                f"{where}.start_s",
                f"starts at {f.start_s:g} s, not before the run ends at {run_s:g} s",
            )


def parse_failsafe(path, table) -> Failsafe:
    if table is None:
        return Failsafe()
    where = f"{path}: failsafe"
    if not isinstance(table, dict):
        _fail(where, "must be a table")
    for key in table:
        if key not in ("safe_state", "link_timeout_ms", "stall_ms", "track_error_m"):
            _fail(
                f"{where}.{key}",
                "unknown key (safe_state, link_timeout_ms, stall_ms, track_error_m)",
            )
    state = table.get("safe_state")
    if state is not None and state not in SAFE_STATES:
        _fail(f"{where}.safe_state", f"must be one of {', '.join(SAFE_STATES)}, got {state!r}")

    def ms(key):
        v = table.get(key)
        return None if v is None else _finite(f"{where}.{key}", v, 0, 60000, integer=True)

    track = table.get("track_error_m")
    if track is not None:
        track = _finite(f"{where}.track_error_m", track, 0.0, 100.0)
    return Failsafe(state, ms("link_timeout_ms"), ms("stall_ms"), track)
