"""The scenario files against the paper and the feasibility analysis."""

import math

import numpy as np
import pytest

from hil_support import SCENARIOS
from omnitrack.design import feasibility, waypoints
from omnitrack.hil.scenario import load_scenario

ALL = sorted(SCENARIOS.glob("*.toml"))


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.stem)
def test_each_scenario_states_its_source_and_the_papers_numbers(path):
    sc = load_scenario(path)
    assert sc.name == path.stem
    assert "Section" in sc.source or "Eq." in sc.source
    assert sc.paper, "a [paper] table with the numbers to compare against"


@pytest.mark.parametrize(
    "name, start", [("rose-paper", (5.0, -1.0, 0.0)), ("astroid-paper", (3.0, -1.0, 0.0))]
)
def test_paper_scenarios_follow_erratum_9_and_lift_the_limit(name, start):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    assert sc.t0_s == sc.duration_s == 150.0
    assert sc.start_pose == start
    # Lifted: above the feedforward's own peak at t0 = 150 s, with room for the feedback.
    assert sc.u_limit > 10 * feasibility.peak_u(sc.robot, sc.kind, sc.t0_s)
    assert len(sc.paper["mean_abs_error_robust"]) == len(sc.paper["mean_abs_error_nonrobust"]) == 3


@pytest.mark.parametrize("name", ["rose-feasible", "rose-feasible-onpath", "astroid-feasible"])
def test_feasible_scenarios_use_the_shortest_feasible_t0(name):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    assert sc.u_limit == 1.0
    assert sc.t0_s == feasibility.shortest_t0(sc.robot, sc.kind, u_max=0.8)
    assert sc.duration_s == sc.t0_s
    # Starts on the path.
    from omnitrack.design import trajectories

    x0 = trajectories.evaluate(sc.kind, np.array([0.0]), sc.t0_s)[0][0]
    np.testing.assert_allclose(sc.start_pose, x0, atol=1e-12)


def test_rose_feasible_onpath_starts_on_the_path_on_the_changed_plant(tmp_path):
    """The pose the plant starts at is that of C, which X_d is for, whatever the load's offset:
    the first step's position error on the changed plant (r0 = 0.3 m) is that of X_d's
    fixed-point evaluation, far below 1 mm."""
    from reference_scorer import RunLog

    from omnitrack.hil import bench

    sc = load_scenario(SCENARIOS / "rose-feasible-onpath.toml")
    assert sc.plants["changed"]["load_offset_m"] == 0.3
    req = bench.Request(
        scenario=sc, controller="robust", plant="changed", out_dir=tmp_path, duration_s=0.01
    )
    result = bench.run(req)
    assert result.ok, result.message
    first = next(RunLog(tmp_path / "run.lcmlog").steps())
    assert first.seq == 0
    error = math.hypot(
        first.telemetry.x_d[0] - first.plant.x[0], first.telemetry.x_d[1] - first.plant.x[1]
    )
    assert error < 1e-3
    # the same run as rose-feasible, which starts there too
    same = load_scenario(SCENARIOS / "rose-feasible.toml")
    keys = ("kind", "t0_s", "duration_s", "start_pose", "u_limit", "seed", "default_plant")
    assert [getattr(sc, k) for k in keys] == [getattr(same, k) for k in keys]
    assert sc.robot.sha256 == same.robot.sha256


def test_circle_is_the_experiment():
    sc = load_scenario(SCENARIOS / "circle.toml")
    assert (sc.kind, sc.duration_s, sc.start_pose, sc.u_limit) == (
        "circle",
        60.0,
        (0.0, 0.0, 0.0),
        1.0,
    )


def test_doorway_crosses_the_frame_on_a_straight_line_within_the_supply():
    sc = load_scenario(SCENARIOS / "doorway.toml")
    assert sc.door.width_m == 1.0
    assert (sc.door.width_m - sc.robot.width_m) / 2 == pytest.approx(0.1335)
    path = waypoints.build(sc.waypoints)
    t = np.linspace(0.0, sc.duration_s, 80001)
    x, v, a = path.evaluate(t)
    (cx, cy), h = sc.door.centre, sc.door.heading_rad
    along = (x[:, 0] - cx) * math.cos(h) + (x[:, 1] - cy) * math.sin(h)
    lateral = -(x[:, 0] - cx) * math.sin(h) + (x[:, 1] - cy) * math.cos(h)
    inside = np.abs(along) <= sc.door.depth_m / 2
    assert inside.any() and np.abs(lateral[inside]).max() < 1e-12
    loaded = sc.robot.replace(
        **{
            k: v
            for k, v in sc.plants["loaded"].items()
            if k in ("load_mass_kg", "load_offset_m", "load_angle_rad")
        }
    )
    for robot in (sc.robot, loaded):
        assert np.abs(feasibility.feedforward(robot, x, v, a)).max() <= 0.8
    assert sc.plants["loaded"]["load_mass_kg"] == 10.0 and sc.plants["loaded"]["load_offset_m"] > 0


def test_waypoint_segments_reproduce_the_path():
    sc = load_scenario(SCENARIOS / "doorway.toml")
    path = waypoints.build(sc.waypoints)
    for i, seg in enumerate(path.segments):
        for u in (0.0, 0.37, 1.0):
            t = path.times[i] + u * seg.duration_s
            expect = path.evaluate([t])[0][0]
            got = [sum(seg.coeff[k, j] * u**j for j in range(6)) for k in range(3)]
            np.testing.assert_allclose(got, expect, atol=1e-9)
