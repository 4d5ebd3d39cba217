"""Every key of metrics.json, declared once: its name, unit and meaning, how it is computed from
the run's arrays (RunArrays, over run_record.RunRecord), and how a campaign reduces it over its
runs. metrics.json (logs/metrics.py), the campaign's summary and table (campaign/engine.py), the
metrics a campaign may limit (campaign/spec.py) and docs/metrics.md (scripts/gen_metrics_doc.py)
all come from METRICS.

A metric's `compute` takes the run's arrays and the metrics above it (RunArrays.metrics), and
gives its value; a metric another module adds (the bench's `faults` and `design`) has none. Sums
are correctly rounded (math.fsum): the same log always gives the same bits.
"""

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from omnitrack.design.control import wrap_angles
from omnitrack.logs import native, theorem1, verdict
from omnitrack.messages import protocol

# |u_i| above u_limit by more than this counts as saturated (one Q11.20 LSB is 1e-6).
SATURATION_EPS = 1e-6
AXES = ("x", "y", "theta")  # the parts of a pose metric, as runs.parquet names its columns

# metrics.json's section of the facts that describe the link, not the run: the rest, the score,
# is the same on every link (logs/replay.py).
LINK = "link"

# How a campaign reduces a metric over its runs (campaign/engine.py summarize).
REDUCTIONS = {
    "percentiles": "p50, p95, p99 and max of each numeric column, over the runs that have it",
    "count": "the number of runs where it is true",
    "none": "not reduced",
}


@dataclasses.dataclass(frozen=True)
class Metric:
    name: str  # metrics.json's key
    unit: str  # "" for a count, a flag, a note or a group
    meaning: str  # one line
    compute: Callable[["RunArrays"], Any] | None  # None: `by` adds it
    campaign: str = "percentiles"  # a key of REDUCTIONS
    parts: tuple[str, ...] = ()  # a list's components, each a column of runs.parquet
    keys: tuple[str, ...] = ()  # a group's keys
    table: int | None = None  # its column's place in the campaign's table
    table_part: str | None = None  # of a list: the component the table shows
    limit: tuple[str, ...] = ()  # the columns a campaign may limit ("" is the metric itself)
    when: Callable[["RunArrays"], bool] | None = None  # whether a run has it (None: every run)
    by: tuple[str, ...] = ("logs/metric_registry.py",)  # its modules, under host/omnitrack
    link: bool = False  # a fact of the link, in metrics.json's `link` section, not of the score

    @property
    def key(self) -> str:
        """Its dotted place in metrics.json ("link.realtime_factor")."""
        return f"{LINK}.{self.name}" if self.link else self.name

    def columns(self) -> list[str]:
        """Its columns in a campaign's runs.parquet, without the "m." prefix."""
        if self.parts:
            return [f"{self.key}.{p}" for p in self.parts]
        if self.keys:
            return [f"{self.key}.{k}" for k in self.keys]
        return [self.key]


def _fsum(a) -> float:
    """The correctly rounded sum: the same bits whatever the order of the terms."""
    a = np.asarray(a, dtype=np.float64).ravel()
    compiled = native.exact_sum(a)
    return compiled if compiled is not None else math.fsum(a.tolist())


def _max(a) -> float:
    """max(0, a), NaN if any term is NaN."""
    return float(max(0.0, np.max(a))) if len(a) else 0.0


def _quadratic_sum(r, rows) -> float:
    """sum over rows x of x^T r x."""
    return _fsum(theorem1.quadratic(r, [rows[:, i] for i in range(3)])) if len(rows) else 0.0


class RunArrays:
    """A run's arrays and what several metrics share, each computed once when first asked for.
    The caller sets `path` (the path search's sum, max and count) and `bound`, `why_not`
    (Theorem 1's evaluation, or why there is none) before the metrics are computed."""

    def __init__(self, run, info):
        self.run, self.info = run, info
        # the log's own record: a replayed run's link facts are its
        self.recorded = run.recorded if run.recorded is not None else run
        self.tel, self.plant = run.telemetry, run.plant
        self.steps = len(self.tel)
        self.path: tuple[float, float, int] = (0.0, 0.0, 0)
        self.bound: Any = None
        self.why_not: str | None = None
        self.back_to_back: dict | None = None  # logs/replay.py's check, for a replayed run
        self.metrics: dict = {}  # the metrics computed so far, in METRICS' order

    @functools.cached_property
    def x_d(self):
        return self.tel["x_d"].astype(np.float64)

    @functools.cached_property
    def x(self):
        return self.plant["x"].astype(np.float64)

    @functools.cached_property
    def status(self):
        return self.tel["status"].astype(np.int64)

    @functools.cached_property
    def sampled(self):
        # A link that carries X_d and u only on some steps (CAN's slow telemetry) leaves them NaN
        # on the others: those steps are not sampled; the firmware never sends a NaN.
        return ~np.isnan(self.x_d).any(axis=1)

    @functools.cached_property
    def e(self):
        """X_d - X of the true pose, theta wrapped to [-pi, pi)."""
        e = self.x_d - self.x
        e[:, 2] = wrap_angles(e[:, 2])
        return e

    @functools.cached_property
    def abs_e(self):
        return np.abs(self.e[self.sampled])

    @functools.cached_property
    def u(self):
        return self.tel["u"].astype(np.float64)

    @functools.cached_property
    def u_sampled(self):
        return ~np.isnan(self.u).any(axis=1)

    @functools.cached_property
    def u_abs(self):
        """max_i |u_i| of each step."""
        return np.abs(self.u).max(axis=1)

    @functools.cached_property
    def n_u(self) -> int:
        return int(self.u_sampled.sum())

    @functools.cached_property
    def tripped(self):
        """The steps answered in the safe state."""
        return np.flatnonzero(self.status & protocol.STATUS_FAILSAFE)

    @functools.cached_property
    def first_safe(self):
        """The supervisor's first unsolicited command in the safe state, or None: the clock
        ticks' answers are unsolicited too, and only one in the safe state is a trip."""
        unsolicited = self.run.unsolicited
        safe = np.flatnonzero(unsolicited["status"] & protocol.STATUS_FAILSAFE)
        return unsolicited[safe[0]] if len(safe) else None


def _mean_abs_error(c: RunArrays) -> list:
    n = len(c.abs_e)
    return [_fsum(c.abs_e[:, i]) / max(n, 1) for i in range(3)]


def _max_abs_error(c: RunArrays) -> list:
    return [_max(c.abs_e[:, i]) for i in range(3)]


def _position_errors(c: RunArrays) -> tuple[float, float]:
    return verdict.position_errors(c.metrics["mean_abs_error"], c.metrics["max_abs_error"])


def _energy(c: RunArrays, field: str) -> float:
    return c.info.control_period_s * _quadratic_sum(
        c.info.r_weight, c.tel[field].astype(np.float64)
    )


def _energy_electrical(c: RunArrays) -> float:
    final = c.run.final_plant
    return float(final.energy_electrical_j) if final is not None else float("nan")


def _saturated_fraction(c: RunArrays) -> float:
    u_abs = c.u_abs[c.u_sampled]
    saturated = int(np.count_nonzero(u_abs > c.info.u_limit + SATURATION_EPS))
    return saturated / max(c.n_u, 1)


def _diverged(c: RunArrays) -> bool:
    finite = bool(
        np.all(np.where(c.sampled[:, None], np.isfinite(c.e), np.isfinite(c.x)))
        and np.all(np.isfinite(c.u_abs) | ~c.u_sampled)
    )
    return not finite or c.metrics["max_position_error_m"] > c.info.divergence_error_m


def _status_errors(c: RunArrays) -> int:
    return int(np.bitwise_or.reduce(c.status & protocol.STATUS_ERR_MASK)) if c.steps else 0


def _realtime_factor(c: RunArrays) -> float:
    # From the first answered step to the last: start-up and shut-down are not stepping.
    utime = c.recorded.utime
    steps = len(utime)
    wall = (int(utime[-1]) - int(utime[0])) / 1e6 if steps > 1 else 0.0
    return (steps - 1) * c.info.control_period_s / wall if wall > 0 else 0.0


def _foreign_reported(c: RunArrays) -> int:
    status = c.recorded.telemetry["status"].astype(np.int64)
    return int(np.count_nonzero(status & protocol.STATUS_FOREIGN))


def _mean_path_error(c: RunArrays) -> float | None:
    path_sum, _, n_path = c.path
    return path_sum / n_path if n_path else None


def _max_path_error(c: RunArrays) -> float | None:
    _, path_max, n_path = c.path
    return path_max if n_path else None


def _off_path(c: RunArrays) -> bool:
    # the scenario's bound holds for the distance to the path as it does for the set point's
    _, path_max, n_path = c.path
    return n_path > 0 and not path_max <= c.info.divergence_error_m


def _time_lag(c: RunArrays) -> float | None:
    lags = c.tel["time_lag"].astype(np.float64)
    lags = lags[np.isfinite(lags)]  # CAN carries it on the slow telemetry's steps only
    return float(lags[-1]) if len(lags) else None


def _door(c: RunArrays) -> dict:
    """The path error in the door frame: C's distance from the door's centre line, along which
    the desired path runs through the frame, on the steps C is within the frame's depth."""
    info, x = c.info, c.x
    ch, sh = math.cos(info.door_heading), math.sin(info.door_heading)
    dx, dy = x[:, 0] - info.door_centre[0], x[:, 1] - info.door_centre[1]
    along, lateral = dx * ch + dy * sh, -dx * sh + dy * ch
    inside = np.abs(along) <= info.door_depth_m / 2
    lateral = np.abs(lateral[inside])
    door_max = float(np.max(lateral[~np.isnan(lateral)], initial=0.0))
    clearance = (info.door_width_m - info.robot_width_m) / 2
    steps = int(inside.sum())
    return {
        "max_path_error_m": door_max,
        "clearance_m": clearance,
        "steps_in_frame": steps,
        "passes": steps > 0 and door_max < clearance,
    }


def _failsafe(c: RunArrays) -> dict:
    """The supervisor's first safe-state reply, and its unsolicited command between samples."""
    fault_mask = protocol.STATUS_FAULT_MASK
    tripped, first_safe = c.tripped, c.first_safe
    first_step = int(c.tel["seq"][tripped[0]]) if len(tripped) else None
    causes = int(np.bitwise_or.reduce(c.status[tripped] & fault_mask)) if len(tripped) else 0
    if first_safe is not None:
        causes |= int(first_safe["status"]) & fault_mask
    return {
        "tripped": first_step is not None or first_safe is not None,
        "first_step": first_step,
        "unsolicited_utime_us": int(first_safe["utime"]) if first_safe is not None else None,
        "causes": causes,
    }


def _theorem1(c: RunArrays) -> dict:
    if c.bound is not None:
        return c.bound.result(c.run.final_plant)
    return theorem1.not_evaluated(c.why_not or "no steps")


def _info(field: str) -> Callable[[RunArrays], Any]:
    return lambda c: getattr(c.info, field)


def _count(bit: str) -> Callable[[RunArrays], int]:
    """The steps whose status has the bit (named: the constants load with the build, on use)."""
    return lambda c: int(np.count_nonzero(c.status & getattr(protocol, bit)))


M = Metric
METRICS: tuple[Metric, ...] = (
    M("scenario", "", "the scenario's name (bench_info_t)", _info("scenario"), "none"),
    M("controller", "", "the control law: robust or nonrobust", _info("controller"), "none"),
    M("plant", "", "the true parameter set of the plant", _info("plant"), "none"),
    M("seed", "", "the seed of the measurement noise", _info("seed"), "none"),
    M("steps", "", "the steps the log holds, telemetry and true state paired", lambda c: c.steps),
    M("expected_steps", "", "the steps of the run (bench_info_t)", _info("steps")),
    M(
        "missing_steps",
        "",
        "expected_steps less steps: lost steps, or a log of another run's length",
        lambda c: c.info.steps - c.steps,
    ),
    M(
        "simulated_s",
        "s",
        "the steps times the control period",
        lambda c: c.steps * c.info.control_period_s,
    ),
    M(
        "mean_abs_error",
        "m, m, rad",
        "mean |X_d - X| of the true pose per axis, over the steps that carry X_d",
        _mean_abs_error,
        parts=AXES,
        table=3,
        table_part="theta",
        limit=("theta",),
    ),
    M(
        "max_abs_error",
        "m, m, rad",
        "max |X_d - X| of the true pose per axis, over the steps that carry X_d",
        _max_abs_error,
        parts=AXES,
        limit=("theta",),
    ),
    M(
        "mean_position_error_m",
        "m",
        "the norm of mean_abs_error's x and y",
        lambda c: _position_errors(c)[0],
        table=1,
        limit=("",),
    ),
    M(
        "max_position_error_m",
        "m",
        "the norm of max_abs_error's x and y",
        lambda c: _position_errors(c)[1],
        table=2,
        limit=("",),
    ),
    M(
        "energy_uRu",
        "",
        "Section 6's energy, int U^T R U dt, U the command sent to the bridges (normalised)",
        lambda c: _energy(c, "duty"),
        table=4,
        limit=("",),
    ),
    M(
        "energy_uhRuh",
        "",
        "int U_H^T R U_H dt, the robust term of the cost of Eq. (26)",
        lambda c: _energy(c, "u_h"),
    ),
    M(
        "energy_electrical_J",
        "J",
        "the electrical energy the plant drew over the run (its last state)",
        _energy_electrical,
        limit=("",),
    ),
    M(
        "saturated_fraction",
        "",
        "the fraction of the steps carrying u whose max |u_i| passes u_limit by over 1e-6",
        _saturated_fraction,
        table=5,
        limit=("",),
    ),
    M(
        "peak_abs_u",
        "",
        "the largest |u_i| of the steps carrying u (1.0 is the 12 V supply)",
        lambda c: _max(c.u_abs[c.u_sampled]),
        limit=("",),
    ),
    M("u_limit", "", "the run's |u_i| limit (bench_info_t)", _info("u_limit")),
    M(
        "diverged",
        "",
        "a non-finite error or u, or max_position_error_m beyond divergence_error_m",
        _diverged,
        "count",
    ),
    M(
        "divergence_error_m",
        "m",
        "the position and path error beyond which a run has diverged (the scenario's limits)",
        _info("divergence_error_m"),
    ),
    M(
        "disarmed_steps",
        "",
        "the steps the firmware answered with its bridges off",
        _count("STATUS_DISARMED"),
    ),
    M(
        "status_errors",
        "",
        "the union of the firmware's error bits (telemetry_t.status) over the run",
        _status_errors,
    ),
    M(
        "realtime_factor",
        "",
        "simulated seconds per second of the logger's clock, over the recorded steps",
        _realtime_factor,
        link=True,
    ),
    M(
        "mean_path_error_m",
        "m",
        "the true position's mean distance to the path's curve; null if the log has no path",
        _mean_path_error,
    ),
    M(
        "max_path_error_m",
        "m",
        "the true position's largest distance to the path's curve; null if the log has no path",
        _max_path_error,
    ),
    M(
        "off_path",
        "",
        "max_path_error_m beyond divergence_error_m, which fails the run",
        _off_path,
        "none",
    ),
    M(
        "time_lag_s",
        "s",
        "how far the path's clock lagged the wall clock at the last step that carried it",
        _time_lag,
    ),
    M(
        "door",
        "m",
        "the path error in the door frame against the clearance it leaves (door runs only)",
        _door,
        keys=("max_path_error_m", "clearance_m", "steps_in_frame", "passes"),
        when=lambda c: bool(c.info.has_door),
    ),
    M(
        "failsafe",
        "",
        "whether, at which step and why the supervisor first went to the safe state",
        _failsafe,
        keys=("tripped", "first_step", "unsolicited_utime_us", "causes"),
    ),
    M(
        "theorem1",
        "",
        "both sides of Theorem 1's dissipation inequality over the run (docs/theorem1.md)",
        _theorem1,
        keys=theorem1.KEYS,
        by=("logs/theorem1.py",),
    ),
    M(
        "foreign_messages",
        "",
        "messages of another session, counted and ignored",
        lambda c: c.run.foreign,
        link=True,
    ),
    M(
        "conflicting_messages",
        "",
        "second messages for a step whose bytes differ from the first's (a second sender)",
        lambda c: c.run.conflicts,
        link=True,
    ),
    M(
        "foreign_reported_steps",
        "",
        "the steps whose recorded reply says the firmware refused a foreign message",
        _foreign_reported,
        link=True,
    ),
    M(
        "malformed_messages",
        "",
        "messages of a run's type whose body is not one message of it",
        lambda c: c.run.malformed.count,
        link=True,
    ),
    M(
        "back_to_back",
        "",
        "the target's bridges of each step against the host build's replay (logs/replay.py)",
        lambda c: c.back_to_back,
        "none",
        keys=("steps", "differ", "target_only", "host_only", "first_difference"),
        when=lambda c: c.back_to_back is not None,
        by=("logs/replay.py",),
    ),
    M(
        "ok",
        "",
        "the run's one verdict (logs/verdict.py judge()), the bench's faults judged with it",
        lambda c: verdict.judge(c.metrics) is None,
        "none",
    ),
    M(
        "faults",
        "",
        "each injected fault's measured outcome against its stated one (docs/faults.md)",
        None,
        "none",
        by=("logs/outcome.py", "hil/bench.py"),
    ),
    M(
        "name",
        "",
        "the link the run took: sil, lcm or can",
        None,
        "none",
        by=("hil/bench.py",),
        link=True,
    ),
    M(
        "wall_s",
        "s",
        "the run's wall-clock time, from its start to its log's close",
        None,
        by=("hil/bench.py",),
        link=True,
    ),
    M(
        "stale_commands",
        "",
        "the target's answers to a repeated step (the start-up handshake's), ignored",
        None,
        by=("hil/bench.py",),
        link=True,
    ),
    M(
        "plant_saw",
        "",
        "what the plant counted of the run's channels and commands (not in the log)",
        None,
        keys=("conflicts", "foreign", "free_run_steps", "malformed", "safe_commands"),
        by=("hil/bench.py",),
        link=True,
    ),
    M(
        "can",
        "",
        "the CAN traffic the bench heard, and the refusals the firmware's heartbeats reported "
        "(CAN runs only)",
        None,
        keys=("bad_frames", "frames", "heartbeats", "last_refusal", "refused"),
        by=("hil/can_transport.py", "hil/bench.py"),
        link=True,
    ),
    M(
        "design",
        "",
        "the robot file the firmware's gains came from, and the SHA-256 of its bytes",
        None,
        "none",
        keys=("robot_file", "sha256"),
        by=("hil/bench.py",),
    ),
)
BY_NAME = {m.name: m for m in METRICS}


def compute(c: RunArrays) -> dict:
    """The metrics of the run, in METRICS' order: each one that this module computes and the
    run has."""
    for m in METRICS:
        if m.compute is not None and (m.when is None or m.when(c)):
            value = m.compute(c)
            if m.link:
                c.metrics.setdefault(LINK, {})[m.name] = value
            else:
                c.metrics[m.name] = value
    return c.metrics


def metric_of(column: str) -> Metric | None:
    """The metric of a column of runs.parquet ("m.theorem1.lhs"), or None."""
    if not column.startswith("m."):
        return None
    name = column[2:]
    if name.startswith(LINK + "."):
        m = BY_NAME.get(name[len(LINK) + 1 :].partition(".")[0])
        return m if m is not None and m.link else None
    m = BY_NAME.get(name.partition(".")[0])
    return m if m is not None and not m.link else None


def reduced(column: str, reduction: str) -> bool:
    """Whether a campaign reduces the column so."""
    m = metric_of(column)
    return m is not None and m.campaign == reduction


def table_columns() -> tuple[str, ...]:
    """The columns of the campaign's table, in their places."""
    shown = sorted((m.table, m.name) for m in METRICS if m.table is not None)
    parts = {m.name: m.table_part for m in METRICS}
    return tuple(n if parts[n] is None else f"{n}.{parts[n]}" for _, n in shown)


def limit_columns() -> tuple[str, ...]:
    """The columns a campaign may state a limit on (campaign.limits)."""
    return tuple(f"{m.key}.{p}" if p else m.key for m in METRICS for p in m.limit)


def _cell(text: str) -> str:
    return text.replace("|", "\\|") if text else "—"


def markdown() -> str:
    """docs/metrics.md: the table of METRICS."""
    lines = [
        "# metrics.json",
        "",
        "<!-- generated from host/omnitrack/logs/metric_registry.py by scripts/gen_metrics_doc.py;"
        " do not edit -->",
        "",
        "Every key of a run's metrics.json (`omnitrack hil run`, `omnitrack log metrics`, a",
        "campaign's record.json), in the order `log metrics` prints them; the bench adds those",
        "computed by hil/, which the log alone does not give. The keys `link.*` describe the",
        "link (its section of metrics.json); the rest is the score, bit for bit the same on",
        "every link: X_d, u and the path clock come from the host build's replay of the run's",
        "recorded inputs (host/omnitrack/logs/replay.py). Errors are those of the TRUE pose",
        "(plant_state_t) against X_d, theta wrapped to [-pi, pi). A campaign's runs.parquet",
        "has a column `m.KEY` for each, `m.KEY.PART` for each part of a list or key of a",
        "group; its summary.json reduces each over the runs as the table says:",
        "",
        *(f"- {name}: {text}" for name, text in REDUCTIONS.items()),
        "",
        "| key | unit | meaning | campaign | computed by |",
        "|---|---|---|---|---|",
    ]
    for m in METRICS:
        name = f"`{m.key}`"
        if m.parts:
            name += f" [{', '.join(m.parts)}]"
        if m.keys:
            name += ": " + ", ".join(f"`{k}`" for k in m.keys)
        campaign = m.campaign
        if m.table is not None:
            campaign += f", table column {m.table}"
        if m.limit:
            limited = ", ".join(f"`{c}`" for c in limit_columns() if c.split(".")[0] == m.name)
            campaign += f", may be limited ({limited})"
        by = ", ".join(f"`host/omnitrack/{b}`" for b in m.by)
        lines.append(f"| {name} | {_cell(m.unit)} | {_cell(m.meaning)} | {campaign} | {by} |")
    return "\n".join(lines) + "\n"
