"""The search of `omnitrack gains tune` without campaigns: candidates, their robot files, the
path length behind energy per metre, the Pareto front and the choice, and the recheck of a
design's sampled loop with the gains the firmware holds."""

import math

import numpy as np
import pytest

from host_support import ROOT
from omnitrack.design import gains, sampling, trajectories, tune
from omnitrack.design.robot import load_robot
from omnitrack.errors import InputError

PAPER = ROOT / "gains" / "paper_robot.toml"


def test_the_grid_is_every_combination_and_refuses_bad_values():
    g = tune.grid([1.0, 1e-3], [1.0, 2.0], [0.5], [1.0, 1.5])
    assert len(g) == 2 * 2 * 1 * 2
    assert len({c.name for c in g}) == len(g)
    for bad in ([0.0], [math.inf], [-1.0]):
        with pytest.raises(InputError, match="R scale"):
            tune.grid(bad, [1.0], [0.5])
    for bad in ([1.0], [0.0], [1.5]):
        with pytest.raises(InputError, match="gamma fraction: must be a number in \\(0, 1\\)"):
            tune.grid([1.0], [1.0], bad)
    with pytest.raises(InputError, match="Q scale: no value"):
        tune.grid([1.0], [], [0.5])


def test_a_candidates_robot_file_is_the_robot_with_its_weights(tmp_path):
    base = load_robot(PAPER)
    c = tune.Candidate(r_scale=1e-2, q_scale=2.0, gamma_frac=0.9, kp_scale=1.5, kd_scale=0.5)
    path = tmp_path / "v.toml"
    path.write_text(tune.variant_text(PAPER, c, "variant", "a test\ncandidate"))
    assert path.read_text().startswith("# a test\n# candidate\n")
    r = load_robot(path)
    assert r.name == "variant"
    np.testing.assert_allclose(r.R, 1e-2 * base.R, rtol=1e-15)
    np.testing.assert_allclose(r.Q, 2.0 * base.Q, rtol=1e-15)
    np.testing.assert_allclose(r.kp, 1.5 * np.asarray(base.kp), rtol=1e-15)
    np.testing.assert_allclose(r.kd, 0.5 * np.asarray(base.kd), rtol=1e-15)
    # gamma is 0.9 of the bound of Eq. (23): 2 R^-1 - gamma^2 I > 0
    bound = math.sqrt(2 / np.linalg.eigvalsh(r.R).max())
    assert r.gamma == pytest.approx(0.9 * bound, rel=1e-12)
    assert r.mass_kg == base.mass_kg and r.armature_resistance_ohm == base.armature_resistance_ohm
    gains.build(r)  # through the same checks as a shipped design


def test_the_circles_length_is_its_arc_and_the_roses_its_polyline():
    # Eq. (31): radius 1, 0.05 pi rad/s for 60 s
    assert tune.path_length_m("circle", 60.0, 60.0) == pytest.approx(3 * math.pi, rel=1e-9)
    t = np.linspace(0.0, 279.6, 400001)
    x, _, _ = trajectories.evaluate("rose", t, 279.6)
    polyline = float(np.hypot(np.diff(x[:, 0]), np.diff(x[:, 1])).sum())
    assert tune.path_length_m("rose", 279.6, 279.6) == pytest.approx(polyline, rel=1e-6)
    assert math.isnan(tune.path_length_m("waypoints", 1.0, 1.0))


def _e(name, error, energy, sat=0.0, status="ok"):
    c = tune.Candidate(r_scale=float(name))
    return tune.Evaluation(
        c, status, runs=4, error_p95_m=error, saturated_p95=sat, energy_per_m_j=energy
    )


def test_the_front_keeps_the_undominated_and_the_choice_obeys_the_constraints():
    a = _e(1, 0.010, 100.0)
    b = _e(2, 0.005, 200.0)
    c = _e(3, 0.006, 250.0)  # dominated by b
    d = _e(4, 0.002, 400.0, sat=0.6)
    e = _e(5, 0.001, 50.0, status="refused")
    evals = [a, b, c, d, e]
    assert tune.pareto(evals) == [d, b, a]
    assert tune.choose(evals, max_saturated=0.5, max_energy_per_m=math.inf) is b
    assert tune.choose(evals, max_saturated=1.0, max_energy_per_m=math.inf) is d
    assert tune.choose(evals, max_saturated=0.5, max_energy_per_m=150.0) is a
    assert tune.choose(evals, max_saturated=0.5, max_energy_per_m=10.0) is None


def test_a_campaign_with_a_failed_run_fails_the_candidate():
    c = tune.Candidate()
    ok = {
        "scenario": "s",
        "status": "ok",
        "m.mean_position_error_m": 0.01,
        "m.saturated_fraction": 0.1,
        "m.energy_electrical_J": 50.0,
        "m.energy_uRu": 3.0,
    }
    paths = {"s": tune.RunPath("circle", 60.0, 60.0)}
    e = tune.evaluate_rows(
        c,
        [ok, dict(ok, **{"m.mean_position_error_m": 0.03})],
        paths,
        "m.mean_position_error_m",
    )
    assert e.status == "ok"
    assert e.energy_per_m_j == pytest.approx(50.0 / tune.path_length_m("circle", 60.0, 60.0))
    assert e.error_p95_m == pytest.approx(np.percentile([0.01, 0.03], 95))
    assert e.lag_p95 == 0.0
    bad = dict(ok, status="failed", message="diverged")
    e = tune.evaluate_rows(c, [ok, bad], paths, "m.mean_position_error_m")
    assert e.status == "failed" and "diverged" in e.reason


def test_a_time_scaled_run_pays_its_energy_over_the_metres_its_clock_drove():
    # the circle of Eq. (31) at constant speed: a clock 20 s behind after 60 s drove 2/3 of it
    c = tune.Candidate()
    row = {
        "scenario": "s",
        "status": "ok",
        "m.mean_path_error_m": 0.002,
        "m.saturated_fraction": 0.0,
        "m.energy_electrical_J": 600.0,
        "m.energy_uRu": 3.0,
        "m.time_lag_s": 20.0,
    }
    path = tune.RunPath("circle", 60.0, 60.0)
    full = tune.path_length_m("circle", 60.0, 60.0)
    assert path.driven_m(20.0) == pytest.approx(full * 2 / 3, rel=1e-6)
    assert path.driven_m(None) == full and path.driven_m(90.0) == 0.0
    e = tune.evaluate_rows(c, [row], {"s": path}, "m.mean_path_error_m")
    assert e.energy_per_m_j == pytest.approx(600.0 / (full * 2 / 3), rel=1e-6)
    assert e.lag_p95 == pytest.approx(1 / 3)
    assert tune.choose([e], 1.0, math.inf, max_lag=0.5) is e
    assert tune.choose([e], 1.0, math.inf, max_lag=0.3) is None
    # a clock that never moved drove nothing: no energy per metre, not a division by zero
    e = tune.evaluate_rows(
        c, [dict(row, **{"m.time_lag_s": 60.0})], {"s": path}, "m.mean_path_error_m"
    )
    assert math.isnan(e.energy_per_m_j) and e.lag_p95 == 1.0


@pytest.mark.parametrize("robot", ["paper_robot.toml", "paper_robot_strong.toml"])
def test_the_quantised_sampled_loop_keeps_the_designed_poles(robot):
    gs = gains.build(load_robot(ROOT / "gains" / robot))
    r = tune.recheck(gs)
    assert r.stable
    # quantisation moves no sampled pole measurably from the real gains' loop
    real = np.sort_complex(sampling.analyse(gs.robot, gs.design).sampled_poles)
    a0, b1, _ = sampling.feedback(gs.robot, gs.design)
    q = {c.name: np.asarray(c.quantised, dtype=float) for c in gs.constants}
    k = np.hstack([np.diag(q["KP"].ravel()), np.diag(q["KD"].ravel())]) + q["KH"]
    held = np.sort_complex(np.linalg.eigvals(sampling.delayed_loop(a0, b1, k, r.period_s)))
    assert np.abs(held - real).max() < 1e-5 and r.quantisation_shift < 1e-5
    # the paper's slow poles stay at e^{pT}; the strong design's fast ones move with the latency
    slow = np.abs(r.continuous_poles) * r.period_s < 0.01
    assert np.abs(r.sampled_poles[slow] - r.expected[slow]).max() < 1e-5
