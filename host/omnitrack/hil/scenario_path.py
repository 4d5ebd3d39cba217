"""A scenario's [path]: the kind, the run's duration, t0, the start pose and the waypoints, each
refused when the file is read if the firmware would refuse or truncate it, or if it is beyond
the stated bounds (DURATION_MAX_S; the poses and speeds of omnitrack.design.ranges)."""

import dataclasses
import math

from omnitrack.design import ranges, waypoints
from omnitrack.design.formats import Q20
from omnitrack.errors import InputError
from omnitrack.messages import protocol, run_fields

KINDS = ("rose", "astroid", "circle", "waypoints")
# and the run options that [path] sets (hil/msg/run.toml), read by scenario.py
KEYS = ("kind", "duration_s", "t0_s", "start_pose", "waypoints") + run_fields.scenario_keys("path")
# A run's simulated time: a day, far beyond any scenario (the longest ships at 426 s) and
# within what a run counts in steps at any control period (2^31 steps at 100 us is 59 h).
DURATION_MAX_S = 86_400.0
T0_MIN_S, T0_MAX_S = 1.0, 2**31 / 1e6  # t0 of the rose and astroid: [1 s, 2^31 us)
INT32_LIMIT = 2**31
_WAYPOINT_RANGES = (
    ranges.Range(0.0, DURATION_MAX_S, unit="s"),
    ranges.POSE["x"],
    ranges.POSE["y"],
    ranges.POSE["theta"],
    ranges.Range(-ranges.SPEED_MAX_MPS, ranges.SPEED_MAX_MPS, unit="m/s"),
    ranges.Range(-ranges.SPEED_MAX_MPS, ranges.SPEED_MAX_MPS, unit="m/s"),
    ranges.Range(-ranges.SPEED_MAX_MPS, ranges.SPEED_MAX_MPS, unit="rad/s"),
)


@dataclasses.dataclass(frozen=True)
class ScenarioPath:
    kind: str
    duration_s: float
    t0_s: float
    start_pose: tuple
    waypoints: list


def _fail(where, why):
    raise InputError(f"{where}: {why}")


def check_duration(where: str, value) -> float:
    """A run's simulated time: a finite number of seconds in (0, DURATION_MAX_S]."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(where, f"must be a finite number of seconds, got {value!r}")
    if value <= 0:
        _fail(where, f"must be > 0, got {value!r}")
    if value > DURATION_MAX_S:
        _fail(where, f"must be at most {DURATION_MAX_S:g} s (one day), got {value!r}")
    return float(value)


def _waypoints(where: str, raw) -> list:
    if not isinstance(raw, list) or len(raw) < 2:
        _fail(where, "must list at least two [t, x, y, theta, xdot, ydot, thetadot] rows")
    rows = []
    for i, row in enumerate(raw):
        if not isinstance(row, list) or len(row) != 7:
            _fail(f"{where}[{i}]", "must be [t, x, y, theta, xdot, ydot, thetadot]")
        rows.append(tuple(r.check(f"{where}[{i}]", v) for r, v in zip(_WAYPOINT_RANGES, row)))
    times = [w[0] for w in rows]
    if times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:])):
        _fail(where, "times must start at 0 and increase")
    _check_segments(where, rows)
    return rows


def _check_segments(where: str, rows) -> None:
    """What the firmware holds of a waypoint path (path_t, protocol PATH_*): its segments, each
    lasting PATH_MIN_DURATION_US to 2^31 us, with coefficients within Q11.20."""
    segments = waypoints.build(rows).segments
    if len(segments) > protocol.PATH_MAX_SEGMENTS:
        _fail(where, f"{len(segments)} segments, the firmware holds {protocol.PATH_MAX_SEGMENTS}")
    shortest, longest = protocol.PATH_MIN_DURATION_US, INT32_LIMIT
    if not all(shortest <= round(s.duration_s * 1e6) < longest for s in segments):
        _fail(
            where,
            f"segments must last {shortest / 1e6:g} s to {longest // 10**6} s (the firmware's)",
        )
    # as path_t rounds them: |round(c 2^20)| < 2^31
    if max(abs(float(c)) for s in segments for c in s.coeff.flat) * Q20 >= INT32_LIMIT - 0.5:
        _fail(where, "a segment's coefficients exceed the firmware's Q11.20")


def parse(path, table) -> ScenarioPath:
    """The [path] table of the scenario file `path`."""
    if not isinstance(table, dict):
        _fail(f"{path}: path", "missing table" if table is None else "must be a table")
    for key in table:
        if key not in KEYS:
            _fail(f"{path}: path.{key}", f"unknown key ({', '.join(KEYS)})")
    kind = table.get("kind")
    if kind not in KINDS:
        _fail(f"{path}: path.kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    duration = check_duration(f"{path}: path.duration_s", table.get("duration_s"))
    where = f"{path}: path.t0_s"
    t0 = check_duration(where, table.get("t0_s", duration))
    # the firmware's own range (ot_traj_init): refused here, not as a run answered disarmed
    if kind in ("rose", "astroid") and not (T0_MIN_S <= t0 < T0_MAX_S):
        _fail(where, f"must lie in [{T0_MIN_S:g}, {T0_MAX_S:g}) s (the firmware's range), got {t0}")
    start = ranges.check_pose(f"{path}: path.start_pose", table.get("start_pose"))
    rows = []
    if kind == "waypoints":
        rows = _waypoints(f"{path}: path.waypoints", table.get("waypoints"))
    elif "waypoints" in table:
        _fail(f"{path}: path.waypoints", f"not read by a {kind} path")
    return ScenarioPath(kind, duration, t0, start, rows)
