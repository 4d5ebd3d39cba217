"""`omnitrack path plan`: the timing of a scenario's path for a robot model, as fast as the
supply allows (design/topp.py), or feasible on every plant of an uncertainty box; with the same
bound on the scenario's true plant beside it, so that what not knowing the plant costs is a
figure.

The plan is the clock rate r(s) of the path's own nominal time s: the firmware evaluates the path
at its clock tau, with d tau / dt = r(tau) (ot_timescale.h's chain rule gives the feedforward).
Its timing table holds r at uniform knots of s in Q2.14 (hil/msg/plan_t.lcm), each knot the
least rate within one knot spacing of it, so that the linear interpolation between knots stays
at or below the profile.
"""

import dataclasses
import itertools
import math
import zlib
from pathlib import Path

import numpy as np

from omnitrack.atomic_files import make_dir, write_json_atomic
from omnitrack.campaign.spec import VARIABLE, load_campaign
from omnitrack.design import path_dynamics, topp, topp_energy
from omnitrack.design.robot import Robot
from omnitrack.errors import InputError
from omnitrack.hil.scenario import Scenario
from omnitrack.messages import protocol

GRID_POINTS = 16000
TABLE_KNOTS_MAX = protocol.PLAN_MAX_KNOTS
RATE_ONE = protocol.PLAN_RATE_ONE  # the knots' Q2.14
BOX_DRAWS = 16
OBJECTIVES = ("time", "energy")
ENERGY_GRID = 3000  # the energy objective's grid, at most: SLSQP differentiates on it
FRONT = (1.0, 1.25, 1.5, 1.75, 2.0)  # --front: durations, times the minimum
LONGEST = 4.0  # --duration: at most this times the minimum
ENDS = ("rest", "free")
HEADROOM_MAX = 0.5
RATE_MAX_MAX = 1.0  # the firmware's clock never runs ahead of the nominal path


@dataclasses.dataclass(frozen=True)
class Options:
    objective: str = "time"
    headroom: float = 0.05  # the share of the input limit left to the feedback
    rate_max: float = 1.0  # the clock never runs faster than this times the nominal path
    ends: str = "rest"
    grid_points: int = GRID_POINTS
    uncertainty: Path | None = None  # a campaign file whose [vary] is the box
    plant: str | None = None  # the scenario's plant set for the true bound; None: its default
    # plan on that plant set's own parameters instead of the robot file's (a reference: what a
    # plan could do if the plant were known)
    model_is_plant: bool = False
    duration_s: float | None = None  # --objective energy: the duration to plan for
    front: bool = False  # also the least energy from the minimum time to twice it
    knots: int = TABLE_KNOTS_MAX  # the timing table's knots, at most

    def check(self) -> None:
        if self.objective not in OBJECTIVES:
            raise InputError(f"--objective: one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        if (self.objective == "energy") != (self.duration_s is not None):
            raise InputError("--duration goes with --objective energy, and only with it")
        if self.duration_s is not None and not (
            math.isfinite(self.duration_s) and self.duration_s > 0
        ):
            raise InputError(f"--duration: a duration > 0 s, got {self.duration_s!r}")
        if not (math.isfinite(self.headroom) and 0.0 <= self.headroom <= HEADROOM_MAX):
            raise InputError(f"--headroom: 0..{HEADROOM_MAX}, got {self.headroom!r}")
        if not (math.isfinite(self.rate_max) and 0.05 <= self.rate_max <= RATE_MAX_MAX):
            raise InputError(f"--rate-max: 0.05..{RATE_MAX_MAX}, got {self.rate_max!r}")
        if self.ends not in ENDS:
            raise InputError(f"--ends: one of {', '.join(ENDS)}, got {self.ends!r}")
        if not 2 <= self.knots <= TABLE_KNOTS_MAX:
            raise InputError(f"--knots: 2..{TABLE_KNOTS_MAX}, got {self.knots!r}")
        if not 100 <= self.grid_points <= 200000:
            raise InputError(f"--grid: 100..200000 points, got {self.grid_points!r}")


def _box_plants(box: Path, base: dict, seed: int) -> list[dict]:
    """The plants of an uncertainty box: its corners (each varied parameter at its low and
    high end, a per-wheel one for all wheels at once) and BOX_DRAWS draws."""
    campaign = load_campaign(box)
    if not campaign.vary:
        raise InputError(f"{box}: no [vary] table: not an uncertainty box")
    names = sorted(campaign.vary)
    ends = []
    for name in names:
        dist = campaign.vary[name]
        if dist.kind != "uniform":
            raise InputError(
                f"{box}: vary.{name}: the planner takes uniform ranges, not {dist.kind}"
            )
        lo, hi = dist.args["low"], dist.args["high"]
        ends.append([[lo] * 3, [hi] * 3] if dist.width else [lo, hi])
    plants = [
        dict(base, **dict(zip(names, corner, strict=True))) for corner in itertools.product(*ends)
    ]
    rng = np.random.default_rng(seed)
    for _ in range(BOX_DRAWS):
        plants.append(dict(base, **{n: campaign.vary[n].draw(rng, VARIABLE[n]) for n in names}))
    return plants


def _dynamics(robot: Robot, plants: list[dict], s, X, V, A) -> path_dynamics.PathDynamics:
    dyn = None
    for plant in plants:
        one = path_dynamics.coefficients(robot, plant, s, X, V, A)
        dyn = one if dyn is None else dyn.stack(one)
    assert dyn is not None
    return dyn


def _robot_plant(robot: Robot) -> dict:
    """The robot file's own model as a run's parameters: no Coulomb friction (it holds none)."""
    return {"coulomb_friction_n": (0.0, 0.0, 0.0)}


def _binding(profile: topp.Profile, u: np.ndarray, u_max: float, rate_max: float) -> dict:
    """Where the profile is limited: by the input (within 0.5 % of u_max) or by the rate cap."""
    by_u = np.abs(u).max(axis=1) >= u_max * 0.995
    by_rate = profile.rate >= rate_max * 0.9999
    intervals, start = [], None
    for i, b in enumerate(by_u):
        if b and start is None:
            start = i
        if (not b or i == len(by_u) - 1) and start is not None:
            end = i if b else i - 1
            intervals.append([round(float(profile.s[start]), 3), round(float(profile.s[end]), 3)])
            start = None
    return {
        "input_fraction": float(by_u.mean()),
        "rate_cap_fraction": float(by_rate.mean()),
        "input_intervals_s": intervals,
    }


def timing_table(profile: topp.Profile, knots_max: int = TABLE_KNOTS_MAX) -> dict:
    """r at uniform knots of s, Q2.14: each knot the least rate within one knot spacing of it,
    so that both ends of every chord, and so the chord, lie at or below the profile between."""
    span_us = float(profile.s[-1] - profile.s[0]) * 1e6
    knot_us = max(protocol.PLAN_MIN_KNOT_US, math.ceil(span_us / (knots_max - 1)))
    if knot_us > protocol.PLAN_MAX_KNOT_US:
        raise InputError(f"a path of {span_us / 1e6:g} s is longer than a plan spans")
    n = min(knots_max, math.ceil(span_us / knot_us) + 1)
    knots = profile.s[0] + np.arange(n) * knot_us * 1e-6
    rates = []
    for k in knots:
        window = (profile.s >= k - knot_us * 1e-6) & (profile.s <= k + knot_us * 1e-6)
        r = float(profile.rate[window].min()) if window.any() else float(profile.rate[-1])
        rates.append(min(RATE_ONE, max(0, math.floor(r * RATE_ONE))))
    return {
        "format": "rate r(s), Q2.14 (16384 = the nominal rate), at s = k * knot_us, linear between",
        "knot_us": knot_us,
        "rates_q14": rates,
        "crc32": crc32(rates),
    }


def crc32(rates) -> int:
    """CRC-32 (IEEE) of the rates as little-endian 16-bit words (firmware/core/ot_plan.h)."""
    return zlib.crc32(b"".join(int(r).to_bytes(2, "little") for r in rates))


def _energy_planner(robot, model, dyn, energy, X, V, u_max, opt, fastest):
    """duration -> (the least-energy profile on the fine grid, its point on the front), planned
    on a grid of at most ENERGY_GRID points, under the constraints of every plant in dyn; the
    energy is the model's (`energy`, a topp_energy.Energy on it)."""
    s = dyn.s
    step = max(1, (len(s) - 1) // ENERGY_GRID)
    pick = np.arange(0, len(s), step)
    if pick[-1] != len(s) - 1:
        pick = np.append(pick, len(s) - 1)
    coarse = path_dynamics.PathDynamics(s[pick], dyn.A[pick], dyn.B[pick], dyn.C[pick], dyn.D[pick])
    start = topp.Profile(s[pick], fastest.rate[pick], fastest.accel[pick], True)

    def energy_of(duration):
        p = topp_energy.plan(
            coarse, robot, model, X[pick], V[pick], u_max, duration, start, opt.rate_max,
            opt.ends == "rest",
        )  # fmt: skip
        if not p.feasible:
            raise InputError(f"no timing of {duration:.2f} s keeps |u| <= {u_max:g}")
        rate = np.sqrt(np.interp(s, p.s, p.rate**2))  # as the planner interpolates it
        accel = np.append(np.diff(rate**2) / (2 * np.diff(s)), 0.0)
        fine = topp.Profile(s, rate, accel, True)
        regen, without = energy.joules(rate)
        point = {
            "duration_s": fine.duration_s,
            "energy_j_with_regeneration": regen,
            "energy_j_without_regeneration": without,
        }
        return fine, point

    return energy_of


def plan(sc: Scenario, robot: Robot, opt: Options) -> dict:
    """The plan of sc's path for `robot` (and the box), with the true plant's bound."""
    opt.check()
    plant_name = opt.plant or sc.default_plant
    true_params = sc.true_parameters(plant_name)
    s = np.linspace(0.0, sc.duration_s, opt.grid_points + 1)
    X, V, A = sc.desired(s)
    u_max = sc.u_limit * (1.0 - opt.headroom)
    start = 0.0 if opt.ends == "rest" else None
    model = true_params if opt.model_is_plant else _robot_plant(robot)
    if opt.model_is_plant:
        robot = sc.robot
    plants = [model] if opt.uncertainty is None else _box_plants(opt.uncertainty, model, sc.seed)
    dyn = _dynamics(robot, plants, s, X, V, A)
    profile = topp.plan(dyn, u_max, opt.rate_max, start, start)
    if not profile.feasible:
        raise InputError(
            f"{sc.path}: no timing keeps |u| <= {u_max:g} on "
            + ("every plant of the box" if opt.uncertainty else "the robot file's model")
        )
    minimum_s = profile.duration_s
    model_dyn = path_dynamics.coefficients(robot, model, s, X, V, A)
    energy = topp_energy.Energy(model_dyn, robot, model, X, V)
    energy_of = _energy_planner(robot, model, dyn, energy, X, V, u_max, opt, profile)
    fastest = energy.joules(profile.rate)
    # the front's first point is the time-optimal plan itself
    first = {
        "duration_s": minimum_s,
        "energy_j_with_regeneration": fastest[0],
        "energy_j_without_regeneration": fastest[1],
    }
    front = [first] + [energy_of(f * minimum_s)[1] for f in FRONT[1:]] if opt.front else None
    if opt.duration_s is not None:  # the energy objective (Options.check)
        if not minimum_s <= opt.duration_s <= LONGEST * minimum_s:
            raise InputError(
                f"--duration {opt.duration_s:g} s: the minimum time is {minimum_s:.2f} s, and a "
                f"plan lasts at most {LONGEST:g} times it"
            )
        profile, _ = energy_of(opt.duration_s)
    u = dyn.u(profile.rate, profile.accel)
    true_dyn = path_dynamics.coefficients(sc.robot, true_params, s, X, V, A)
    bound = topp.plan(true_dyn, sc.u_limit, opt.rate_max, start, start)
    # the time-optimal plan's energy is the front's first point, already computed
    with_regen, without = energy.joules(profile.rate) if opt.duration_s is not None else fastest
    length = float(np.sum(np.hypot(np.diff(X[:, 0]), np.diff(X[:, 1]))))
    return {
        "scenario": str(sc.path),
        "path": sc.kind,
        "robot_file": robot.path,
        "model": f"plant {plant_name}" if opt.model_is_plant else "the robot file",
        "robot_sha256": robot.sha256,
        "uncertainty": None if opt.uncertainty is None else str(opt.uncertainty),
        "plants_planned_for": len(plants),
        "objective": opt.objective,
        "headroom": opt.headroom,
        "u_max": u_max,
        "rate_max": opt.rate_max,
        "ends": opt.ends,
        "grid_points": len(s),
        "nominal_duration_s": float(sc.duration_s),
        "duration_s": profile.duration_s,
        "time_lost_s": profile.duration_s - float(sc.duration_s),
        "min_rate": float(profile.rate[1:-1].min()),
        "peak_abs_u": float(np.abs(u).max()),
        "minimum_duration_s": minimum_s,
        "path_length_m": length,
        "energy_j": {"with_regeneration": with_regen, "without_regeneration": without},
        "energy_j_per_m": {
            "with_regeneration": with_regen / length,
            "without_regeneration": without / length,
        },
        "front": front,
        "limit_binds": _binding(profile, u, u_max, opt.rate_max),
        "true_plant_bound": {
            "plant": plant_name,
            "u_max": sc.u_limit,
            "duration_s": bound.duration_s,
            "time_lost_s": bound.duration_s - float(sc.duration_s),
        },
        "cost_of_the_model_s": profile.duration_s - bound.duration_s,
        "timing_table": timing_table(profile, opt.knots),
        "_profile": profile,
        "_u": u,
    }


def write(result: dict, out: Path) -> None:
    """plan.json, plan.png and, with a front, front.png in out."""
    make_dir(out)
    profile, u = result.pop("_profile"), result.pop("_u")
    from omnitrack.logs import plot  # matplotlib loads only here

    title = f"{Path(result['scenario']).stem}: {result['duration_s']:.1f} s"
    plot.plan_png(
        profile.s,
        profile.rate,
        np.abs(u).max(axis=1),
        result["u_max"],
        out / "plan.png",
        title=title,
    )
    if result["front"]:
        plot.front_png(
            result["front"], result["path_length_m"], out / "front.png", points=[], title=title
        )
    write_json_atomic(out / "plan.json", result)
