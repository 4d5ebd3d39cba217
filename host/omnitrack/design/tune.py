"""The search of `omnitrack gains tune`: design weights around a robot file (R scale, Q scale, gamma
as a fraction of its largest value, optionally K_P and K_D scales), the error-energy Pareto front
of the candidates a campaign judged, the choice under the actuator's constraints, and the check
of the chosen design after sampling at the control period and quantisation."""

import dataclasses
import difflib
import itertools
import math
import tomllib
from pathlib import Path

import numpy as np

from omnitrack import tomlfile
from omnitrack.design import sampling, trajectories
from omnitrack.errors import InputError

SCALE_MIN, SCALE_MAX = 1e-9, 1e9
PATH_SAMPLES = 20001


@dataclasses.dataclass(frozen=True)
class Candidate:
    r_scale: float = 1.0  # R' = r_scale R
    q_scale: float = 1.0  # Q' = q_scale Q (Q' - I must stay positive definite)
    gamma_frac: float = 0.5  # gamma' = gamma_frac sqrt(2 / lambda_max(R')): Eq. (23) needs < 1
    kp_scale: float = 1.0
    kd_scale: float = 1.0

    @property
    def name(self) -> str:
        parts = [f"r{self.r_scale:.0e}", f"q{self.q_scale:g}", f"g{self.gamma_frac:g}"]
        if self.kp_scale != 1.0:
            parts.append(f"kp{self.kp_scale:g}")
        if self.kd_scale != 1.0:
            parts.append(f"kd{self.kd_scale:g}")
        # a C identifier: the robot's name names the header's constants
        return "_".join(parts).replace("+", "").replace("-", "m").replace(".", "p")


def grid(r_scales, q_scales, gamma_fracs, kp_scales=(1.0,), kd_scales=(1.0,)) -> list:
    """Every combination, in a fixed order; each value checked (a bad one is InputError)."""
    for what, values, lo, hi in (
        ("R scale", r_scales, SCALE_MIN, SCALE_MAX),
        ("Q scale", q_scales, SCALE_MIN, SCALE_MAX),
        ("gamma fraction", gamma_fracs, 0.0, 1.0),
        ("K_P scale", kp_scales, SCALE_MIN, SCALE_MAX),
        ("K_D scale", kd_scales, SCALE_MIN, SCALE_MAX),
    ):
        if not values:
            raise InputError(f"{what}: no value given")
        for v in values:
            ok = isinstance(v, (int, float)) and math.isfinite(v)
            ok = ok and (lo < v < hi if what == "gamma fraction" else lo <= v <= hi)
            if not ok:
                bound = "in (0, 1)" if what == "gamma fraction" else f"in [{lo:g}, {hi:g}]"
                raise InputError(f"{what}: must be a number {bound}, got {v!r}")
    return [
        Candidate(float(r), float(q), float(g), float(kp), float(kd))
        for r, q, g, kp, kd in itertools.product(
            r_scales, q_scales, gamma_fracs, kp_scales, kd_scales
        )
    ]


def controller_table(data: dict, c: Candidate) -> dict:
    """The robot file's [controller] table with the candidate's weights."""
    ctl = dict(data["controller"])
    r = np.asarray(ctl["r_weight"], dtype=float) * c.r_scale
    q = np.asarray(ctl["q_weight"], dtype=float) * c.q_scale
    r_matrix = np.diag(r) if r.ndim == 1 else r
    gamma_max = math.sqrt(2.0 / float(np.linalg.eigvalsh(r_matrix).max()))
    ctl["r_weight"] = r.tolist()
    ctl["q_weight"] = q.tolist()
    if ctl.get("design", "paper") == "paper":  # an H-infinity design computes its own gamma
        ctl["gamma"] = c.gamma_frac * gamma_max
    ctl["kp_per_s2"] = (np.asarray(ctl["kp_per_s2"], dtype=float) * c.kp_scale).tolist()
    ctl["kd_per_s"] = (np.asarray(ctl["kd_per_s"], dtype=float) * c.kd_scale).tolist()
    return ctl


def variant_text(robot_path, c: Candidate, name: str, comment: str) -> str:
    """A robot file: the given one with the candidate's [controller] and the name `name`,
    headed by `comment` (each line prefixed with '# ')."""
    import tomli_w

    path = Path(robot_path)
    data = tomlfile.load(path)
    if not isinstance(data.get("controller"), dict) or not isinstance(data.get("robot"), dict):
        raise InputError(f"{path}: needs [robot] and [controller] tables")
    data = {**data, "robot": {**data["robot"], "name": name}}
    data["controller"] = controller_table(data, c)
    head = "".join(f"# {line}".rstrip() + "\n" for line in comment.splitlines())
    return head + "\n" + tomli_w.dumps(data)


def path_length_m(kind: str, t0_s: float, duration_s: float) -> float:
    """The planar length of the desired path over the run: the integral of |(xdot_d, ydot_d)|."""
    if kind not in trajectories.PATHS:
        return math.nan
    if duration_s <= 0.0:
        return 0.0
    t = np.linspace(0.0, duration_s, PATH_SAMPLES)
    _, v, _ = trajectories.evaluate(kind, t, t0_s)
    speed = np.hypot(v[:, 0], v[:, 1])
    return float(np.sum((speed[1:] + speed[:-1]) / 2 * np.diff(t)))


@dataclasses.dataclass(frozen=True)
class RunPath:
    """A scenario's path over a run: the metres a run drove are those of its path clock, which
    time scaling leaves behind the run's own time by the run's time lag."""

    kind: str
    t0_s: float
    duration_s: float

    def driven_m(self, time_lag_s) -> float:
        lag = _finite(time_lag_s) or 0.0
        return path_length_m(
            self.kind, self.t0_s, self.duration_s - min(max(lag, 0.0), self.duration_s)
        )


@dataclasses.dataclass
class Evaluation:
    candidate: Candidate
    status: str  # "ok", "refused" (the gains checks), "failed" (the campaign's runs)
    reason: str | None = None
    runs: int = 0
    error_p95_m: float = math.nan  # p95 over the runs of the mean position (or path) error
    saturated_p95: float = math.nan
    energy_per_m_j: float = math.nan  # mean over the runs of electrical J per metre of path
    energy_uRu: float = math.nan  # mean over the runs
    lag_p95: float = math.nan  # p95 over the runs of the path clock's lag over the run's time
    diverged: int = 0


def evaluate_rows(c: Candidate, rows: list, paths: dict, error_key: str) -> Evaluation:
    """A candidate's figures from its campaign's rows; `paths` maps scenario to its RunPath."""
    if not rows:
        return Evaluation(c, "failed", "no run ended")
    bad = [r for r in rows if r["status"] != "ok"]
    errors = [_finite(r.get(error_key)) for r in rows]
    if bad or any(e is None for e in errors):
        first = bad[0] if bad else rows[errors.index(None)]
        why = first.get("message") or f"status {first['status']}"
        return Evaluation(
            c,
            "failed",
            f"{len(bad) or 1} of {len(rows)} runs failed: {why}",
            runs=len(rows),
            diverged=sum(bool(r.get("m.diverged")) for r in rows),
        )
    per_m = []
    lags = []
    for r in rows:
        path = paths.get(r["scenario"])
        if path is None:
            continue
        lags.append((_finite(r.get("m.time_lag_s")) or 0.0) / path.duration_s)
        driven = path.driven_m(r.get("m.time_lag_s"))
        energy = _finite(r.get("m.energy_electrical_J"))
        if energy is not None and math.isfinite(driven) and driven > 0.0:
            per_m.append(energy / driven)
    sat = [_finite(r.get("m.saturated_fraction")) for r in rows]
    return Evaluation(
        c,
        "ok",
        runs=len(rows),
        error_p95_m=float(np.percentile(errors, 95)),
        saturated_p95=float(np.percentile([s for s in sat if s is not None], 95)),
        energy_per_m_j=float(np.mean(per_m)) if per_m else math.nan,
        energy_uRu=float(np.mean([r["m.energy_uRu"] for r in rows])),
        lag_p95=float(np.percentile(lags, 95)) if lags else math.nan,
    )


def _finite(value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value)


def pareto(evals: list) -> list:
    """The evaluated candidates no other beats on both the error and the energy per metre,
    by increasing error."""
    ok = [e for e in evals if e.status == "ok" and math.isfinite(e.energy_per_m_j)]
    front = [
        e
        for e in ok
        if not any(
            o is not e
            and o.error_p95_m <= e.error_p95_m
            and o.energy_per_m_j <= e.energy_per_m_j
            and (o.error_p95_m < e.error_p95_m or o.energy_per_m_j < e.energy_per_m_j)
            for o in ok
        )
    ]
    return sorted(front, key=lambda e: (e.error_p95_m, e.energy_per_m_j))


def choose(evals: list, max_saturated: float, max_energy_per_m: float, max_lag: float = 1.0):
    """The candidate of least p95 error within the constraints, or None. `max_lag` bounds the
    p95 of the path clock's lag as a fraction of the run's time (1: any)."""
    allowed = [
        e
        for e in evals
        if e.status == "ok"
        and e.saturated_p95 <= max_saturated
        and (not math.isfinite(e.energy_per_m_j) or e.energy_per_m_j <= max_energy_per_m)
        and (not math.isfinite(e.lag_p95) or e.lag_p95 <= max_lag)
    ]
    return min(allowed, key=lambda e: (e.error_p95_m, e.energy_per_m_j), default=None)


@dataclasses.dataclass
class Recheck:
    """The chosen design's loop after sampling at the control period and quantisation."""

    period_s: float
    continuous_poles: np.ndarray
    sampled_poles: np.ndarray  # of the quantised gains' delayed sampled loop, matched in order
    expected: np.ndarray  # e^{pT} of each continuous pole
    spectral_radius: float
    worst_shift: float  # max |z - e^{pT}| over the matched poles: latency and sampling
    quantisation_shift: float  # max |z - z_real|, z_real the same loop with the real gains

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0


def recheck(gs) -> Recheck:
    """The delayed sampled loop of omnitrack.design.sampling, with the gains the firmware holds
    (the quantised K_P, K_D and K_H) in place of the real ones."""
    import scipy.optimize

    q = {c.name: np.asarray(c.quantised, dtype=float) for c in gs.constants}
    a0, b1, _ = sampling.feedback(gs.robot, gs.design)
    k = np.hstack([np.diag(q["KP"].ravel()), np.diag(q["KD"].ravel())]) + q["KH"]
    period = gs.robot.control_period_s
    poles = gs.sampled.continuous_poles
    z = np.linalg.eigvals(sampling.delayed_loop(a0, b1, k, period))
    target = np.exp(poles * period)
    _, col = scipy.optimize.linear_sum_assignment(np.abs(target[:, None] - z[None, :]))
    matched = z[col]
    # every pole of the same loop with the real gains, paired with its nearest quantised one
    real = gs.sampled.sampled_poles
    r_idx, z_idx = scipy.optimize.linear_sum_assignment(np.abs(real[:, None] - z[None, :]))
    return Recheck(
        period,
        poles,
        matched,
        target,
        float(np.abs(z).max()),
        float(np.abs(matched - target).max()),
        float(np.abs(real[r_idx] - z[z_idx]).max()),
    )


def diff_text(current_path, chosen_text: str, chosen_name: str) -> str:
    """The [controller] of the current design against the chosen one, as a unified diff."""
    current = tomlfile.load(current_path, "robot file")["controller"]
    chosen = tomllib.loads(chosen_text)["controller"]

    def lines(table):
        return [f"{k} = {table[k]!r}\n" for k in sorted(table)]

    return "".join(
        difflib.unified_diff(
            lines(current), lines(chosen), fromfile=str(current_path), tofile=chosen_name
        )
    )
