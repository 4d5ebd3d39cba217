"""`omnitrack path plan`: the time-optimal timing of a path under the voltage limit.

The recursion (design/topp.py) is checked against toppra (design/topp_toppra.py), whose
linear constraints take the back-EMF term linearised and iterated; the plan's inputs against
the plant's equations evaluated directly (feasibility.true_feedforward); and its optimality
against the fastest uniform slowdown, which is a feasible timing too."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from host_support import ROOT
from omnitrack.design import feasibility, path_dynamics, topp, topp_toppra
from omnitrack.errors import InputError
from omnitrack.hil.scenario import load_scenario
from omnitrack.planning import path_plan

SCENARIOS = ROOT / "hil" / "scenarios"
GRID = 3000


def _dynamics(name, plant="changed", grid=GRID):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    s = np.linspace(0.0, sc.duration_s, grid + 1)
    X, V, A = sc.desired(s)
    params = sc.true_parameters(plant)
    return sc, params, (X, V, A), path_dynamics.coefficients(sc.robot, params, s, X, V, A)


@pytest.mark.parametrize("name", ["rose-feasible-onpath", "circle"])
def test_the_recursion_and_toppra_agree_on_the_minimum_time(name):
    _, _, _, dyn = _dynamics(name)
    ours = topp.plan(dyn, 1.0, 1.0, 0.0, 0.0)
    theirs = topp_toppra.plan(dyn, 1.0, 1.0, 0.0, 0.0)
    assert ours.feasible and theirs.feasible
    assert abs(ours.duration_s - theirs.duration_s) < 0.01, (ours.duration_s, theirs.duration_s)
    assert np.max(np.abs(ours.rate - theirs.rate)) < 0.02


def test_the_plan_keeps_every_wheel_within_the_limit_on_the_plant_s_own_equations():
    """The rates and accelerations, put into Eq. (10) of the true plant (Coulomb friction with
    its smoothing, as the plant integrates it), need no more than the limit anywhere."""
    sc, params, (X, V, A), dyn = _dynamics("circle")
    profile = topp.plan(dyn, 0.9, 1.0, 0.0, 0.0)
    r, a = profile.rate[:-1, None], profile.accel[:-1, None]
    u = feasibility.true_feedforward(
        sc.robot, params, X[:-1], V[:-1] * r, A[:-1] * r**2 + V[:-1] * a
    )
    assert np.abs(u).max() <= 0.9 + 1e-6
    assert np.abs(u).max() >= 0.9 - 1e-3  # and the limit binds somewhere: it is time-optimal


@pytest.mark.parametrize("name", ["rose-feasible-onpath", "circle"])
def test_no_uniform_slowdown_is_faster(name):
    """The path at a constant rate c (from rest, with the plan's own start and end) is a timing
    too: the slowest c that is feasible gives a longer run than the plan."""
    _, _, _, dyn = _dynamics(name)
    profile = topp.plan(dyn, 1.0, 1.0, None, None)
    lo, hi = 0.01, 1.0
    for _ in range(40):
        c = (lo + hi) / 2
        ok = np.abs(dyn.u(np.full(len(dyn.s), c), np.zeros(len(dyn.s)))).max() <= 1.0
        lo, hi = (c, hi) if ok else (lo, c)
    assert profile.duration_s <= dyn.s[-1] / lo + 1e-6
    if lo < 0.999:
        assert profile.duration_s < dyn.s[-1] / lo - 1.0


def test_the_rose_on_the_changed_plant_needs_five_and_a_half_seconds_more():
    """The bound of the issue that asked for this: 285.1 s for the 279.6 s rose at 12 V, the
    clock never below 0.913."""
    _, _, _, dyn = _dynamics("rose-feasible-onpath", grid=16000)
    profile = topp.plan(dyn, 1.0, 1.0, None, None)
    assert 285.0 < profile.duration_s < 285.3
    assert 0.90 < profile.rate[1:-1].min() < 0.92


def test_a_box_plan_is_feasible_on_a_draw_it_was_not_planned_for(tmp_path):
    """Planned for the corners and draws of paper-uncertainty, the plan holds on another draw
    of the box."""
    sc = load_scenario(SCENARIOS / "circle.toml")
    opt = path_plan.Options(
        grid_points=1500, uncertainty=ROOT / "hil" / "campaigns" / "paper-uncertainty.toml"
    )
    result = path_plan.plan(sc, sc.robot, opt)
    profile = result["_profile"]
    assert result["plants_planned_for"] > 16
    rng = np.random.default_rng(7)
    other = dict(
        sc.true_parameters("changed"),
        load_mass_kg=float(rng.uniform(6, 40)),
        load_offset_m=float(rng.uniform(0, 0.35)),
        load_angle_rad=float(rng.uniform(0, 2 * np.pi)),
        armature_resistance_ohm=float(rng.uniform(0.5, 0.9)),
    )
    X, V, A = sc.desired(profile.s)
    r, a = profile.rate[:-1, None], profile.accel[:-1, None]
    u = feasibility.true_feedforward(
        sc.robot, other, X[:-1], V[:-1] * r, A[:-1] * r**2 + V[:-1] * a
    )
    assert np.abs(u).max() <= result["u_max"] * 1.02


def test_the_timing_table_stays_below_the_profile():
    _, _, _, dyn = _dynamics("circle", grid=6000)
    profile = topp.plan(dyn, 0.9, 1.0, 0.0, 0.0)
    table = path_plan.timing_table(profile)
    rates = np.asarray(table["rates_q14"]) / path_plan.RATE_ONE
    knots = np.arange(len(rates)) * table["knot_us"] * 1e-6
    assert len(rates) <= path_plan.TABLE_KNOTS_MAX and knots[-1] >= profile.s[-1]
    assert np.all(np.interp(profile.s, knots, rates) <= profile.rate + 1e-9)


def _plan_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", "path", "plan", *map(str, args)],
        capture_output=True, text=True, check=False, cwd=ROOT,
    )  # fmt: skip


def test_the_command_writes_plan_json_and_png(tmp_path):
    proc = _plan_cli(SCENARIOS / "circle.toml", "--out", tmp_path, "--grid", "2000")
    assert proc.returncode == 0, proc.stderr
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert (tmp_path / "plan.png").stat().st_size > 0
    assert plan["duration_s"] > plan["nominal_duration_s"] - 1e-9
    assert plan["true_plant_bound"]["plant"] == "changed"
    assert plan["peak_abs_u"] <= plan["u_max"] + 1e-6


@pytest.mark.parametrize(
    "args,why",
    [
        (["--headroom", "nan"], "--headroom"),
        (["--plant", "nosuch"], "unknown plant 'nosuch'"),
    ],
)
def test_bad_options_get_one_line_and_exit_2(tmp_path, args, why):
    proc = _plan_cli(SCENARIOS / "circle.toml", "--out", tmp_path / "o", "--grid", "500", *args)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert why in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "o" / "plan.json").exists()


@pytest.mark.parametrize(
    "options,why",
    [
        ({"headroom": 0.9}, "--headroom: 0..0.5"),
        ({"rate_max": 0.0}, "--rate-max: 0.05..1"),
        ({"uncertainty": ROOT / "gains" / "paper_robot.toml"}, "paper_robot.toml"),
        ({"objective": "energy"}, "--duration goes with --objective energy"),
        ({"duration_s": 100.0}, "--duration goes with --objective energy"),
        ({"objective": "energy", "duration_s": 10.0}, "the minimum time is"),
    ],
)
def test_bad_options_are_refused(options, why):
    sc = load_scenario(SCENARIOS / "circle.toml")
    with pytest.raises(InputError, match=re.escape(why)):
        path_plan.plan(sc, sc.robot, path_plan.Options(grid_points=500, **options))


def test_the_energy_plan_at_one_and_a_half_times_the_minimum_uses_less_energy():
    """For a duration of 1.5 times the minimum, the least-energy timing lasts that long, keeps
    the limit (within the fine grid's interpolation) and takes less electrical energy than the
    time-optimal one, on the same model."""
    from omnitrack.design import topp_energy

    sc, params, (X, V, A), dyn = _dynamics("circle", grid=800)
    fastest = topp.plan(dyn, 0.95, 1.0, 0.0, 0.0)
    slow = topp_energy.plan(dyn, sc.robot, params, X, V, 0.95, 1.5 * fastest.duration_s, fastest)
    assert slow.feasible
    assert abs(slow.duration_s - 1.5 * fastest.duration_s) < 0.01 * fastest.duration_s
    assert np.abs(dyn.u(slow.rate, slow.accel))[:-1].max() <= 0.95 + 1e-6
    energy = topp_energy.Energy(dyn, sc.robot, params, X, V)
    assert energy.joules(slow.rate)[1] < 0.9 * energy.joules(fastest.rate)[1]
