"""Theorem 1 measured on bench runs (docs/theorem1.md), the firmware inside the plant (SIL): it
holds where its assumptions do (no saturation, a smooth delta), and fails under saturation on
the nominal plant, where the saturation deficit, which delta leaves out, is the disturbance."""

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from reference_scorer import RunLog

from hil_support import ROOT, SCENARIOS
from omnitrack.design.robot import load_robot
from omnitrack.design.synthesis import synthesise
from omnitrack.hil import bench, compiled
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import theorem1

PAPER_ROBOT = ROOT / "gains" / "paper_robot.toml"
STRONG_ROBOT = ROOT / "gains" / "paper_robot_strong.toml"


def scenario_with_limit(tmp: Path, name: str, u_limit: float) -> Path:
    """hil/scenarios/NAME.toml with [actuator] u_limit replaced, under a name of its own."""
    text = (SCENARIOS / f"{name}.toml").read_text()
    text = re.sub(r"(?m)^u_limit = .*$", f"u_limit = {u_limit}", text, count=1)
    path = tmp / f"{name}-limit.toml"
    path.write_text(text.replace(f'name = "{name}"', f'name = "{name}-limit"', 1))
    sc = load_scenario(path)
    assert sc.u_limit == u_limit and sc.name == f"{name}-limit"
    return path


def run(tmp: Path, scenario: Path, plant: str, duration_s: float, **overrides):
    sc = load_scenario(scenario)
    req = Request(
        scenario=sc,
        controller="robust",
        plant=plant,
        out_dir=tmp / sc.name,
        duration_s=duration_s,
        transport="sil",
        plot=False,
        plant_overrides=overrides,
    )
    res = bench.run(req)
    assert res.ok, res.message
    saved = json.loads((res.out_dir / "metrics.json").read_text())
    assert saved["theorem1"] == res.metrics["theorem1"]
    return res.metrics, res.out_dir / "run.lcmlog"


def balance(log_path: Path, use_command: bool = False) -> dict:
    """The terms of the energy balance of docs/theorem1.md, from the log's decoded messages:
    V(T) + int chi^T Q chi + int |gamma w - delta/gamma|^2 against V(0) + gamma^-2 int |delta|^2.
    use_command: delta with the firmware's unsaturated u in place of the duty the plant
    received, so that the saturation deficit is inside delta."""
    robot = load_robot(PAPER_ROBOT)
    syn = synthesise(robot)
    log = RunLog(log_path)
    rows = [
        (s.telemetry.x_d, s.telemetry.v_d, s.plant.x, s.plant.v, s.telemetry.duty, s.telemetry.u)
        for s in log.steps()
    ]
    x_d, v_d, x, v, duty, u = (np.array([r[i] for r in rows]) for i in range(6))
    x = np.vstack([x, log.final_plant.x])
    v = np.vstack([v, log.final_plant.v])
    h = log.info.control_period_s
    chi = theorem1.chi_of(x_d, v_d, x[:-1], v[:-1])
    nominal = theorem1.NominalModel(robot)
    delta = theorem1.delta_of(nominal, x[:-1], v[:-1], x[1:], v[1:], u if use_command else duty, h)
    ends = theorem1.evaluate(syn.P, robot.Q, robot.gamma, chi, delta, h)
    w = chi @ syn.P @ syn.B1
    g = robot.gamma
    square = float(np.sum((g * w - delta / g) ** 2)) * h
    return {**ends, "balance": ends["lhs"] + square}


def test_it_holds_without_saturation_and_with_a_smooth_delta(tmp_path):
    """rose-feasible with the supply limit lifted, on the changed plant without its Coulomb
    friction (whose sign changes would make delta jump): delta is the mass, load and resistance
    change, and the balance closes."""
    scenario = scenario_with_limit(tmp_path, "rose-feasible", 100.0)
    m, log = run(tmp_path, scenario, "changed", 30.0, coulomb_friction_n=[0.0, 0.0, 0.0])
    t1 = m["theorem1"]
    assert m["saturated_fraction"] == 0.0 and t1["int_saturation_sq"] == 0.0
    assert t1["applies"] and t1["holds"] and t1["why"] is None
    assert t1["design"] == "paper_robot" and t1["gamma"] == 1.0
    assert t1["int_chi_sq"] <= t1["int_chi_q"] <= t1["lhs"] < t1["rhs"]  # Q - I > 0 (Eq. 24)
    assert 0.1 < t1["max_delta"] < 10  # the changed plant departs from the nominal model
    # the scorer's stream against the decoded messages, and the energy balance
    b = balance(log)
    assert t1["lhs"] == pytest.approx(b["lhs"], rel=1e-9)
    assert t1["rhs"] == pytest.approx(b["rhs"], rel=1e-9)
    assert b["balance"] == pytest.approx(b["rhs"], rel=1e-2)


def test_it_holds_on_the_nominal_plant(tmp_path):
    """rose-paper on the plant the design assumes, limit lifted: delta is nearly zero and the
    bound is chi(0)'s energy, which the start off the path makes large."""
    m, log = run(tmp_path, SCENARIOS / "rose-paper.toml", "primitive", 20.0)
    t1 = m["theorem1"]
    assert m["saturated_fraction"] == 0.0
    assert t1["holds"] and t1["max_delta"] < 0.05
    assert t1["rhs"] == pytest.approx(t1["v0"], rel=1e-3)
    assert t1["v0"] > 1.0  # (5 m, -1 m, 0) is far from X_d(0)
    b = balance(log)
    assert b["balance"] == pytest.approx(b["rhs"], rel=2e-2)


def test_it_fails_under_saturation_on_the_nominal_plant(tmp_path):
    """rose-paper at 12 V on the nominal plant: delta is nearly zero, so the bound is chi(0)'s
    energy, but the plant receives the clipped duty, not the law's U: the deficit drives chi
    and is in no term of the bound. Put the deficit into delta and the balance closes again."""
    scenario = scenario_with_limit(tmp_path, "rose-paper", 1.0)
    m, log = run(tmp_path, scenario, "primitive", 20.0)
    t1 = m["theorem1"]
    assert m["saturated_fraction"] > 0.5
    assert t1["applies"] and not t1["holds"]
    assert t1["lhs"] > 2 * t1["rhs"]
    assert t1["max_delta"] < 0.05 and t1["int_saturation_sq"] > 10 * t1["rhs"]
    measured = balance(log)
    assert measured["balance"] > 2 * measured["rhs"]  # delta does not explain chi
    with_deficit = balance(log, use_command=True)
    assert with_deficit["balance"] == pytest.approx(with_deficit["rhs"], rel=1e-2)


def test_the_design_is_the_one_compiled_into_the_controller(tmp_path):
    scenario_robot = load_robot(PAPER_ROBOT)
    carried = compiled.compiled_design(bench.plant_executable(), [PAPER_ROBOT, STRONG_ROBOT])
    robot, why = compiled.design_robot(carried, scenario_robot)
    assert why is None and robot.name == "paper_robot"
    strong = load_robot(STRONG_ROBOT)
    built = tmp_path / "fw"
    built.write_bytes(b"\x7fELF ... " + strong.sha256.encode() + b" ...")
    carried = compiled.compiled_design(built, [PAPER_ROBOT, STRONG_ROBOT])
    robot, why = compiled.design_robot(carried, scenario_robot)
    assert why is None and robot.name == strong.name
    # a controller that carries no hash (the stand-in) runs the scenario's robot file
    stranger = tmp_path / "other"
    stranger.write_bytes(b"\x7fELF no robot file's hash in here")
    carried = compiled.compiled_design(stranger, [PAPER_ROBOT])
    assert compiled.design_robot(carried, scenario_robot) == (scenario_robot, None)
    # one that carries the hash of a robot file nobody named is not scored with a guess
    robot, why = compiled.design_robot(compiled.record(None, "ab" * 32), scenario_robot)
    assert robot is None and "no known robot file" in why


def test_a_fifo_among_the_robot_files_is_passed_over_not_waited_on(tmp_path):
    # the robot files beside a scenario are hashed to name the design: a FIFO there, with no
    # writer, would block a plain read for ever
    strong = load_robot(STRONG_ROBOT)
    os.mkfifo(tmp_path / "a_fifo.toml")
    (tmp_path / "b_strong.toml").write_bytes(Path(STRONG_ROBOT).read_bytes())
    built = tmp_path / "fw"
    built.write_bytes(b"\x7fELF ... " + strong.sha256.encode() + b" ...")
    carried = compiled.compiled_design(built, sorted(tmp_path.glob("*.toml")))
    assert carried == compiled.record(str(tmp_path / "b_strong.toml"), strong.sha256)
    # nor is a FIFO given as the executable
    os.mkfifo(tmp_path / "fw-fifo")
    assert compiled.compiled_design(tmp_path / "fw-fifo", [STRONG_ROBOT]) == compiled.record(
        None, None
    )
