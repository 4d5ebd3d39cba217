"""`omnitrack identify` against the plant's known parameters, and the design for planned runs
(gains/paper_robot_planned.toml) on a plan made from the identified robot file (not from the
plant's true parameters), in SIL on the changed plant at 12 V: the figures the planned-timing
issue asks for, the electrical energy per metre of path driven among them."""

import json
import math

import numpy as np
import pytest

from hil_support import ROOT, SCENARIOS, hil_cli, omnitrack_cli
from omnitrack.hil.scenario import load_scenario

TUNED = ROOT / "gains" / "paper_robot_tuned.toml"
PLANNED = ROOT / "gains" / "paper_robot_planned.toml"
ROSE = "rose-feasible-onpath"
# three draws of paper-uncertainty's box besides the changed plant
DRAWS = [
    {"load_mass_kg": 12.0, "load_offset_m": 0.1, "load_angle_rad": 4.0,
     "armature_resistance_ohm": 0.6, "coulomb_friction_n": [0.1, 0.4, 0.25]},
    {"load_mass_kg": 35.0, "load_offset_m": 0.25, "load_angle_rad": 2.5,
     "armature_resistance_ohm": 0.85, "coulomb_friction_n": [0.3, 0.15, 0.2]},
    {"load_mass_kg": 20.0, "load_offset_m": 0.33, "load_angle_rad": 5.8,
     "armature_resistance_ohm": 0.52, "coulomb_friction_n": [0.45, 0.3, 0.1]},
]  # fmt: skip


def _excite(out, draw=None):
    sets = (
        [] if draw is None else [a for k, v in draw.items() for a in ("--set", f"{k}={_text(v)}")]
    )
    proc = hil_cli("run", SCENARIOS / "identify.toml", "--link", "sil", "--out", out, *sets)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def _text(v):
    return ",".join(repr(float(x)) for x in v) if isinstance(v, list) else repr(float(v))


def _identified(run, out, robot=TUNED):
    proc = omnitrack_cli("identify", run, "--robot", robot, "-o", out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads(out.with_suffix(".json").read_text())["estimates"]


def _truth(draw):
    params = load_scenario(SCENARIOS / "identify.toml").true_parameters("changed")
    return dict(params, **(draw or {}))


@pytest.mark.parametrize("which", [None, 0, 1, 2])
def test_identify_finds_the_load_the_resistance_and_the_friction_within_5_percent(tmp_path, which):
    draw = None if which is None else DRAWS[which]
    est = _identified(_excite(tmp_path / "run", draw), tmp_path / "identified.toml")
    truth = _truth(draw)
    for key in (
        "load_mass_kg",
        "load_offset_m",
        "armature_resistance_ohm",
        "viscous_friction_nm_s_per_rad",
    ):
        assert abs(est[key] - truth[key]) <= 0.05 * truth[key], (key, est[key], truth[key])
    # the angle within 5 % of a turn; each rim's friction within 5 % of the largest
    gap = (est["load_angle_rad"] - truth["load_angle_rad"] + math.pi) % (2 * math.pi) - math.pi
    assert abs(gap) <= 0.05 * 2 * math.pi
    friction = np.asarray(truth["coulomb_friction_n"])
    assert np.all(np.abs(np.asarray(est["coulomb_friction_n"]) - friction) <= 0.05 * friction.max())


@pytest.mark.parametrize(
    "args,why",
    [
        (["--robot", ROOT / "gains" / "nosuch.toml"], "nosuch.toml"),
        (["-o", "identified.txt"], "must end in .toml"),
    ],
)
def test_bad_identify_input_gets_one_line_and_exit_2(tmp_path, args, why):
    log = tmp_path / "empty.lcmlog"
    log.write_bytes(b"")
    base = {"--robot": TUNED, "-o": tmp_path / "x.toml"}
    for i in range(0, len(args), 2):
        base[args[i]] = args[i + 1]
    proc = omnitrack_cli("identify", log, *[a for kv in base.items() for a in kv])
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert why in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_a_log_that_is_no_bench_run_is_refused(tmp_path):
    log = tmp_path / "empty.lcmlog"
    log.write_bytes(b"")
    proc = omnitrack_cli("identify", log, "--robot", TUNED, "-o", tmp_path / "x.toml")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "x.toml").exists()


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    out = tmp_path_factory.mktemp("identified")
    _identified(_excite(out / "run"), out / "identified.toml", PLANNED)
    return out / "identified.toml"


def _planned_run(tmp_path, identified, scenario, *plan_options):
    plan = tmp_path / "plan"
    proc = omnitrack_cli(
        "path", "plan", SCENARIOS / f"{scenario}.toml", "--robot", identified, "--out", plan,
        *plan_options,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = tmp_path / "run"
    proc = hil_cli(
        "run", SCENARIOS / f"{scenario}.toml", "--link", "sil", "--design", identified,
        "--plan", plan, "--out", out, "--quiet",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads((plan / "plan.json").read_text()), json.loads(
        (out / "metrics.json").read_text()
    )


@pytest.fixture(scope="module")
def rose_on_time_plan(tmp_path_factory, identified):
    return _planned_run(tmp_path_factory.mktemp("rose-time"), identified, ROSE)


def test_the_rose_on_the_identified_plan_within_2_mm_and_20_s(rose_on_time_plan):
    plan, m = rose_on_time_plan
    assert m["mean_path_error_m"] <= 0.002
    assert m["mean_abs_error"][2] <= 0.01
    assert m["time_lag_s"] <= 20.0
    # the bound from the true plant is beside the plan's own minimum time
    assert 285.0 < plan["true_plant_bound"]["duration_s"] < 285.3
    assert plan["duration_s"] > plan["true_plant_bound"]["duration_s"]


def test_the_circle_on_the_identified_plan_within_1_cm_and_12_s(tmp_path, identified):
    _, m = _planned_run(tmp_path, identified, "circle")
    assert m["max_path_error_m"] <= 0.01
    assert m["time_lag_s"] <= 12.0


def _joules_per_metre(m) -> float:
    """The run's electrical energy per metre of the path it drove: up to where its path clock
    ended (the scenario's time less the time lost)."""
    sc = load_scenario(SCENARIOS / f"{m['scenario']}.toml")
    t = np.linspace(0.0, m["simulated_s"] - m["time_lag_s"], 20001)
    xy = sc.desired(t)[0][:, :2]
    return m["energy_electrical_J"] / float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))


def test_the_energy_plan_at_one_and_a_half_times_the_minimum_uses_less_per_metre(
    tmp_path, identified, rose_on_time_plan
):
    """Per metre driven, the energy-optimal plan at 1.5 times the plan's minimum time uses less
    electrical energy than the time-optimal plan, and less than the tuned design with reactive
    time scaling alone."""
    time_plan, on_time = rose_on_time_plan
    duration = 1.5 * time_plan["duration_s"]
    plan, on_energy = _planned_run(
        tmp_path / "energy", identified, ROSE, "--objective", "energy", "--duration", repr(duration)
    )
    assert plan["objective"] == "energy"
    assert math.isclose(plan["duration_s"], duration, rel_tol=1e-6)
    out = tmp_path / "reactive"
    proc = hil_cli(
        "run", SCENARIOS / f"{ROSE}.toml", "--link", "sil", "--design", TUNED, "--time-scaling",
        "--out", out, "--quiet",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    reactive = json.loads((out / "metrics.json").read_text())
    energy, timed, scaled = map(_joules_per_metre, (on_energy, on_time, reactive))
    assert energy < timed and energy < scaled, (energy, timed, scaled)
