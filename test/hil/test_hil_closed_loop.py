"""Closed-loop runs over LCM: plant and firmware as separate processes, scored from the log."""

import hashlib
import json
import math
from pathlib import Path

import pytest
from reference_scorer import assert_same_metrics, reference_metrics

from hil_support import SCENARIOS, hil_cli
from omnitrack.hil import bench
from omnitrack.hil import target as hil_target
from omnitrack.hil.scenario import design_of, load_scenario
from omnitrack.logs import metrics as run_metrics

ALL_SCENARIOS = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
# Long enough to pass the door frame (hil/scenarios/doorway.toml), short elsewhere.
SHORT_S = {"doorway": 62.0}


# Runs longer than this go over SIL: its commands are the LCM bench's bit for bit
# (test_sil.py), and it runs several times faster.
LCM_MAX_S = 10.0


def run(tmp_path, target, name, controller="robust", plant=None, duration=None, scenario=None):
    sc = scenario or load_scenario(SCENARIOS / f"{name}.toml")
    long_run = (duration or sc.duration_s) > LCM_MAX_S
    req = bench.Request(
        scenario=sc,
        controller=controller,
        plant=plant or sc.default_plant,
        out_dir=tmp_path / f"{sc.name}-{controller}-{plant}",
        duration_s=duration,
        target=target,
        transport="sil" if long_run and target == "posix" else "lcm",
        plot=False,
    )
    result = bench.run(req)
    assert result.ok, result.message
    return result.metrics, req.out_dir


def position_error(m):
    return math.hypot(*m["mean_abs_error"][:2])


@pytest.mark.parametrize("name", ALL_SCENARIOS)
def test_every_scenario_completes_ok(tmp_path, target, name):
    # A fault scenario runs whole: its faults' outcomes are what make it ok (test_hil_faults.py).
    faults = name.startswith("faults-")
    duration = None if faults else SHORT_S.get(name, 3.0)
    m, out = run(tmp_path, target, name, duration=duration)
    # the scorer, on every scenario, against the one that streamed the log message by message
    ours = run_metrics.compute_metrics(out / "run.lcmlog", design_of=design_of)
    assert_same_metrics(ours, reference_metrics(out / "run.lcmlog", design_of=design_of), name)
    if faults:
        assert m["faults"] and all(f["passed"] for f in m["faults"]), m["faults"]
        return
    assert m["ok"], m
    assert m["steps"] == m["expected_steps"] == round(SHORT_S.get(name, 3.0) / 0.001)
    assert m["missing_steps"] == 0
    assert all(math.isfinite(v) for v in m["mean_abs_error"] + m["max_abs_error"])
    if name == "doorway":
        # The robot crosses the frame, and clears it (Section 6: 0.133 m each side).
        assert m["door"]["steps_in_frame"] > 0
        assert m["door"]["clearance_m"] == pytest.approx(0.1335)
        assert m["door"]["passes"] and m["door"]["max_path_error_m"] < 0.1335


@pytest.mark.parametrize("name", ["rose-paper", "astroid-paper"])
def test_robust_beats_nonrobust_on_the_changed_plant(tmp_path, target, name):
    robust, _ = run(tmp_path, target, name, "robust", "changed", duration=40.0)
    nonrobust, _ = run(tmp_path, target, name, "nonrobust", "changed", duration=40.0)
    assert robust["ok"] and nonrobust["ok"]
    assert position_error(robust) < position_error(nonrobust)


# Mean position error |(mean |e_x|, mean |e_y|)| over the first 60 s of rose-feasible, robust
# controller, primitive plant, as measured with the posix firmware: 1.90e-5 m when the bound
# was set (2.09e-5 m with the current firmware). The bound is 1.5 times the first
# figure, rounded up; the plant matches the controller's nominal model here, so what remains
# is encoder quantisation and the firmware's fixed-point arithmetic.
ROSE_FEASIBLE_MEASURED_M = 2.09e-5
ROSE_FEASIBLE_BOUND_M = 3.0e-5


def test_rose_feasible_tracks_within_bound_on_the_primitive_plant(tmp_path, target):
    m, _ = run(tmp_path, target, "rose-feasible", "robust", "primitive", duration=60.0)
    assert m["ok"]
    assert m["saturated_fraction"] == 0.0
    assert position_error(m) < ROSE_FEASIBLE_BOUND_M, m["mean_abs_error"]


def _noisy_scenario(tmp_path, seed):
    text = (SCENARIOS / "rose-feasible.toml").read_text()
    text = text.replace("seed = 1", f"seed = {seed}") + "\n[sensing]\nencoder_noise_counts = 0.8\n"
    path = tmp_path / f"noisy-{seed}.toml"
    path.write_text(text)
    return load_scenario(path)


def test_same_seed_gives_identical_metrics(tmp_path, target):
    """Every key but the link's (the wall clock's) must match bit for bit."""
    a, _ = run(tmp_path / "a", target, None, scenario=_noisy_scenario(tmp_path, 7), duration=4.0)
    b, _ = run(tmp_path / "b", target, None, scenario=_noisy_scenario(tmp_path, 7), duration=4.0)
    c, _ = run(tmp_path / "c", target, None, scenario=_noisy_scenario(tmp_path, 8), duration=4.0)
    strip = lambda m: {k: v for k, v in m.items() if k != "link"}  # noqa: E731
    assert strip(a) == strip(b)
    # The seed does reach the noise: another seed gives other errors.
    assert a["mean_abs_error"] != c["mean_abs_error"]


def test_metrics_recomputed_from_the_log_agree(tmp_path, target):
    m, out = run(tmp_path, target, "circle", duration=3.0)
    saved = json.loads((out / "metrics.json").read_text())
    # the firmware's runs are scored on the host build's replay; the stand-in's on its own
    replay = (lambda info: hil_target.replay_of(info)) if target == "posix" else None
    again = run_metrics.compute_metrics(out / "run.lcmlog", design_of=design_of, replay=replay)
    # and the design, which the log does not carry: the robot file the firmware was built from
    assert saved.keys() == m.keys() == again.keys() | {"design"}
    design = saved.pop("design")
    if target == "posix":  # the stand-in carries no gains header
        assert design == {
            "robot_file": "gains/paper_robot.toml",
            "sha256": hashlib.sha256(Path("gains/paper_robot.toml").read_bytes()).hexdigest(),
        }
    # of the link's facts, the log gives some; the bench adds the others
    link, again_link = saved.pop("link"), again.pop("link")
    assert set(again_link) < set(link)
    assert all(link[k] == v for k, v in again_link.items()), (link, again_link)
    for key in saved:
        if isinstance(saved[key], float):
            assert again[key] == pytest.approx(saved[key], rel=1e-9, abs=1e-12), key
        else:
            assert again[key] == saved[key], key


def test_realtime_mode_paces_steps_to_the_wall_clock(tmp_path, target):
    """With --realtime the plant never runs ahead of the wall clock."""
    proc = hil_cli(
        "run",
        SCENARIOS / "circle.toml",
        "--out",
        tmp_path,
        "--duration",
        "0.5",
        "--target",
        target,
        "--realtime",
        "--quiet",
    )
    assert proc.returncode == 0, proc.stderr
    timing = json.loads((tmp_path / "timing.json").read_text())
    # Step k is sent no earlier than k periods after step 0 was answered.
    assert timing["plant_loop_wall_s"] >= 0.499
    assert json.loads((tmp_path / "metrics.json").read_text())["link"]["realtime_factor"] <= 1.001
    assert (tmp_path / "tracking.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "real-time factor" in proc.stdout and "ok:" in proc.stdout


@pytest.mark.parametrize("name", ["circle", "astroid-paper", "doorway"])
def test_firmware_tracks_like_the_double_precision_law(tmp_path, target, name):
    """The fixed-point firmware against the stand-in running the same law in doubles: the
    same plant, so mean errors and effort agree to 1 % (plus 50 um for near-zero errors)."""
    fixed, _ = run(tmp_path / "fw", target, name, duration=10.0)
    double, _ = run(tmp_path / "double", "standin", name, duration=10.0)
    for a, b in zip(fixed["mean_abs_error"], double["mean_abs_error"]):
        assert abs(a - b) <= 0.01 * b + 5e-5
    assert fixed["energy_uRu"] == pytest.approx(double["energy_uRu"], rel=0.02)
