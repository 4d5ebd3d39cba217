"""The path error of bench runs (--link sil), step by step from their logs: the distance to the
curve never exceeds the distance to the set point on it, and never falls below the distance to
the whole curve, over the first seconds of every scenario in hil/scenarios and over a time-scaled
astroid that passes a cusp; the bench's verdict takes the path error where a scenario bounds it."""

import math

import numpy as np
import pytest
from reference_scorer import RunLog

from hil_support import SCENARIOS
from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import path_error, verdict

NAMES = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
SHORT_S = 3.0
ASTROID = "astroid-feasible, time-scaled"
ASTROID_S = 180.0  # past the astroid's first cusp, (0, 4), at 151 s on its scaled clock
CUSP = (0.0, 4.0)
ON_CURVE_M = 1e-5  # the firmware's set point to the curve's polyline: a few micrometres at most


def _run(out, scenario, duration_s, **kw):
    req = Request(
        scenario=scenario,
        controller="robust",
        plant=scenario.default_plant,
        out_dir=out,
        duration_s=duration_s,
        transport="sil",
        plot=False,
        **kw,
    )
    return bench.run(req)


def _duration(sc) -> float:
    """A few seconds; a fault scenario's up to its last fault's start and half a second on."""
    last = max((f.start_s for f in sc.faults), default=0.0)
    return min(sc.duration_s, max(SHORT_S, last + 0.5))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("path-error")
    out = {}
    for name in NAMES:
        sc = load_scenario(SCENARIOS / f"{name}.toml")
        out[name] = _run(base / name, sc, _duration(sc))
    sc = load_scenario(SCENARIOS / "astroid-feasible.toml")
    out[ASTROID] = _run(base / "astroid-timescaled", sc, ASTROID_S, options={"time_scaling": True})
    return out


class Series:
    """Per step of a run's log: the true position, the set point, the position error and the
    path error as the metrics' search gives it."""

    def __init__(self, log_path):
        log = RunLog(log_path)
        pos, setpoint = [], []
        for step in log.steps():
            pos.append(step.plant.x[:2])
            setpoint.append(step.telemetry.x_d[:2])
        self.curve = path_error.curve_of(log.info)
        self.pos, self.setpoint = np.array(pos), np.array(setpoint)
        self.position_error = np.linalg.norm(self.pos - self.setpoint, axis=1)
        self.search = path_error.LocalSearch(self.curve, path_error.window_segments(), keep=True)
        for (x, y), (xd, yd) in zip(self.pos, self.setpoint):
            self.search.add(x, y, xd, yd)
        self.total, self.worst, self.count = self.search.result()
        self.path_error = np.array(self.search.kept)

    def nearest_on_curve(self, every: int) -> np.ndarray:
        """The distance to the whole curve of every `every`th position."""
        xy = self.pos[::every]
        all_segments = np.arange(self.curve.n)
        return np.concatenate(
            [
                self.curve.distances(xy[i : i + 64], all_segments).min(axis=1)
                for i in range(0, len(xy), 64)
            ]
        )


@pytest.fixture(scope="module")
def series(runs):
    return {name: Series(r.out_dir / "run.lcmlog") for name, r in runs.items()}


@pytest.mark.parametrize("name", [*NAMES, ASTROID])
def test_the_path_error_is_bounded_by_the_position_error_at_every_step(runs, series, name):
    run, s = runs[name], series[name]
    assert run.metrics is not None, run.message
    assert len(s.path_error) == run.metrics["steps"] > 0
    # the metrics are the series' own
    assert s.worst == run.metrics["max_path_error_m"]
    assert s.total / s.count == run.metrics["mean_path_error_m"]
    assert np.all(np.isfinite(s.setpoint)), "SIL carries the set point on every step"
    over = s.path_error - s.position_error
    assert over.max() <= ON_CURVE_M, (int(over.argmax()), over.max())
    # the search itself kept within the bound: the final guard had nothing to cut
    assert s.search.excess <= path_error.LocalSearch.RESTART_M, s.search.excess
    every = 20
    nearest = s.nearest_on_curve(every)
    assert np.all(s.path_error[::every] >= nearest - 1e-9)
    assert run.metrics["max_path_error_m"] <= math.hypot(*run.metrics["max_abs_error"][:2])


def test_the_time_scaled_astroid_passes_a_cusp_and_is_ok(runs, series):
    run, s = runs[ASTROID], series[ASTROID]
    assert run.ok, run.message
    assert run.metrics["time_lag_s"] > 0.0
    tip = np.linalg.norm(s.setpoint - CUSP, axis=1)
    at_tip = int(tip.argmin())
    assert tip[at_tip] < 1e-3
    # the set point went on along the side that leads on, and so did the robot
    assert s.setpoint[-1, 0] < -0.3 and s.pos[-1, 0] < -0.3
    assert s.path_error.max() <= s.position_error.max()


def _doorway_on_the_corridor(tmp_path):
    """doorway.toml with its frame on the corridor at x = 1 m, where the robot passes in the
    first 17 s, and a tenth of a millimetre wider than the robot."""
    text = (SCENARIOS / "doorway.toml").read_text()
    for old, new in [
        ("centre = [2.0, 1.5]", "centre = [1.0, 0.0]"),
        ("heading_rad = 1.5707963267948966   # passage along +y", "heading_rad = 0.0"),
        ("width_m = 1.0", "width_m = 0.7332"),
    ]:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "narrow-door.toml"
    path.write_text(text)
    return load_scenario(path)


def test_a_run_that_hits_the_door_frame_fails_with_its_position_error_in_bound(tmp_path):
    sc = _doorway_on_the_corridor(tmp_path)
    result = _run(tmp_path / "run", sc, 17.0)
    m = result.metrics
    assert m is not None and not result.ok and not m["ok"]
    assert result.message.startswith("the robot hit the door frame: path error"), result.message
    assert m["door"]["steps_in_frame"] > 0 and not m["door"]["passes"]
    assert not m["diverged"] and not m["off_path"] and m["missing_steps"] == 0


def test_a_path_error_beyond_the_divergence_bound_fails_a_run():
    m = {"off_path": True, "max_path_error_m": 5.18, "divergence_error_m": 3.0}
    assert verdict.path_failure(m) == "the run left its path: max path error 5.18 m (limit 3.0 m)"
    door = {"steps_in_frame": 0, "passes": False, "max_path_error_m": 0.0, "clearance_m": 0.1}
    assert verdict.path_failure({"off_path": False, "door": door}) is None
    assert verdict.path_failure({"off_path": False}) is None
