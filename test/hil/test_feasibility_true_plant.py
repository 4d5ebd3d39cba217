"""The feedforward on a run's true plant (omnitrack.design.feasibility.true_feedforward) against
the plant emulator's own physics: held at a point of the path (its pose and velocity), the plant
driven with that u accelerates as the path does. And `hil run` prints the peak it needs before the
run, with a warning where it passes the limit."""

import json
import subprocess

import numpy as np
import pytest

from hil_support import PLANT, SCENARIOS, hil_cli
from omnitrack.design import feasibility, trajectories
from omnitrack.hil.scenario import load_scenario


def _sets(params: dict) -> list:
    args = []
    for key, value in sorted(params.items()):
        text = ",".join(repr(float(v)) for v in value) if isinstance(value, list) else repr(value)
        args += ["--set", f"{key}={text}"]
    return args


def _plant_acceleration(params, x, v, u) -> np.ndarray:
    run = {**params, "x0": list(x), "v0": list(v), "u_limit": 100.0}
    proc = subprocess.run(
        [str(PLANT), "--derivative", ",".join(repr(float(c)) for c in u), *_sets(run)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    return np.array(json.loads(proc.stdout)["xddot"])


@pytest.mark.parametrize(
    "scenario, plant, overrides",
    [
        ("circle", "changed", {}),
        ("rose-paper-12v", "changed", {}),
        ("rose-feasible", "primitive", {"include_wheel_inertia": 1.0, "mass_kg": 45.0}),
    ],
)
def test_the_true_feedforward_drives_the_plant_along_the_path(
    plant_bin, scenario, plant, overrides
):
    sc = load_scenario(SCENARIOS / f"{scenario}.toml")
    params = sc.plant_params(plant, pwm_period_counts=4096, overrides=overrides)
    t = np.linspace(1.0, min(sc.duration_s, sc.t0_s) - 1.0, 7)
    X, V, A = trajectories.evaluate(sc.kind, t, sc.t0_s)
    u = feasibility.true_feedforward(sc.robot, params, X, V, A)
    for k in range(len(t)):
        acc = _plant_acceleration(params, X[k], V[k], u[k])
        np.testing.assert_allclose(acc, A[k], rtol=1e-9, atol=1e-9)
    # the nominal model's feedforward does not: the changed plant is not the robot file's
    if plant == "changed":
        nominal = feasibility.feedforward(sc.robot, X, V, A)
        acc = _plant_acceleration(params, X[3], V[3], nominal[3])
        assert np.linalg.norm(acc[:2] - A[3][:2]) > 1e-3


def test_the_need_is_its_peak_and_where():
    sc = load_scenario(SCENARIOS / "circle.toml")
    params = sc.plant_params("changed", pwm_period_counts=4096)
    t = np.linspace(0.0, 60.0, 6001)
    X, V, A = trajectories.evaluate("circle", t, 0.0)
    need = feasibility.true_need(sc.robot, params, X, V, A, t)
    u = np.abs(feasibility.true_feedforward(sc.robot, params, X, V, A))
    assert need.peak_abs_u == u.max()
    k = int(round(need.at_s / 0.01))
    assert u[k, need.wheel] == need.peak_abs_u
    # about 35 % more than the nominal model asks for on the changed plant (issue figures)
    nominal = np.abs(feasibility.feedforward(sc.robot, X, V, A)).max()
    assert 1.25 < need.peak_abs_u / nominal < 1.45


@pytest.mark.parametrize(
    "scenario, args, warned",
    [
        ("circle", ["--duration", "0.2"], True),
        ("circle", ["--duration", "0.2", "--plant", "primitive"], False),
        (
            "circle",
            ["--duration", "0.2", "--plant", "primitive", "--set", "supply_voltage_v=9"],
            True,
        ),
        ("rose-feasible", ["--duration", "0.2"], False),  # the rose starts at rest
        ("rose-feasible", ["--duration", "200", "--plant", "primitive"], False),
    ],
)
def test_hil_run_prints_the_need_and_warns_beyond_the_limit(tmp_path, scenario, args, warned):
    """Over the run's own span and on its true plant (its set and its overrides): the circle the
    nominal model can drive is beyond a 9 V supply."""
    proc = hil_cli(
        "run",
        SCENARIOS / f"{scenario}.toml",
        "--out",
        tmp_path / "out",
        "--link",
        "sil",
        "--quiet",
        *args,
    )
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.startswith("feasibility:"))
    assert "peak |u|" in line and "limit 1" in line
    assert ("warning:" in proc.stderr) == warned, proc.stderr
    if warned:
        assert "--time-scaling" in proc.stderr
