"""The one verdict (logs/verdict.py): a run whose failsafe trips is not ok in metrics.json, in the
bench's result or in `omnitrack hil`'s printout, and every reader of metrics.json gets the one
that the bench wrote; the position errors are metrics.json's own keys, the norms of the mean and
max |e| in x and y."""

import json
import math

import pytest

from log_support import ROOT
from omnitrack.hil import bench
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import verdict
from omnitrack.logs.metrics import compute_metrics


def _circle(tmp_path, track_error_mm):
    """2 s of the circle over SIL, with the failsafe's tracking bound at `track_error_mm`."""
    text = (ROOT / "hil" / "scenarios" / "circle.toml").read_text()
    text += f"\n[failsafe]\ntrack_error_m = {track_error_mm / 1000}\n"
    path = tmp_path / "circle.toml"
    path.write_text(text)
    return bench.run(
        bench.Request(
            scenario=load_scenario(path),
            controller="robust",
            plant="changed",
            out_dir=tmp_path / "run",
            duration_s=2.0,
            transport="sil",
            plot=False,
            keep_log=True,
        )
    )


@pytest.fixture(scope="module")
def tripped(tmp_path_factory):
    """A run whose failsafe trips on a tracking bound of 1 mm, which the circle's start leaves."""
    return _circle(tmp_path_factory.mktemp("tripped"), 1.0)


def test_a_failsafe_trip_is_not_ok_anywhere(tripped):
    assert tripped.metrics is not None and tripped.metrics["failsafe"]["tripped"]
    assert not tripped.ok
    assert tripped.message.startswith("the failsafe tripped at step "), tripped.message
    assert "the position error beyond its bound" in tripped.message
    written = json.loads((tripped.out_dir / "metrics.json").read_text())
    assert written["ok"] is False
    # the log scored again by `log metrics`' scorer, without the bench: the same verdict
    again = compute_metrics(tripped.out_dir / "run.lcmlog")
    assert again["ok"] is False and verdict.judge(again) == tripped.message


def test_a_clean_run_is_ok_and_its_position_errors_are_its_own_keys(tmp_path):
    clean = _circle(tmp_path, 500.0)
    m = clean.metrics
    assert clean.ok and m["ok"] and verdict.judge(m) is None, clean.message
    mean, peak = m["mean_abs_error"], m["max_abs_error"]
    assert m["mean_position_error_m"] == math.hypot(mean[0], mean[1])
    assert m["max_position_error_m"] == math.hypot(peak[0], peak[1])
    assert m["max_position_error_m"] < m["divergence_error_m"]


def _passing(tripped_metrics) -> dict:
    """The tripped run's metrics with its trip taken away: what judge() passes."""
    m = json.loads(json.dumps(tripped_metrics))
    m["failsafe"]["tripped"] = False
    m["disarmed_steps"] = 0
    return m


def _differ(m):
    m["back_to_back"].update(differ=2, first_difference="step 7: the target sent ...")


@pytest.mark.parametrize(
    "change, why",
    [
        (_differ, "back-to-back: the target's bridges differ from the host build's in 2 of"),
        (lambda m: m["link"].update(conflicting_messages=2), "a second sender on the run's"),
        (lambda m: m.update(steps=m["steps"] - 5, missing_steps=5), "lost steps: the log holds"),
        (lambda m: m.update(disarmed_steps=3), "the firmware disarmed the bridges in 3 of"),
        (lambda m: m.update(diverged=True), "the run diverged: max position error"),
        (lambda m: m.update(off_path=True, max_path_error_m=4.0), "the run left its path"),
        (lambda m: m.update(steps=0), "no step was answered"),
    ],
)
def test_each_rule_fails_a_run_with_its_line(tripped, change, why):
    m = _passing(tripped.metrics)
    assert verdict.judge(m) is None
    change(m)
    assert verdict.judge(m).startswith(why), verdict.judge(m)


def test_what_the_plant_saw_of_a_second_sender_fails_a_run(tripped):
    m = _passing(tripped.metrics)
    assert verdict.judge(m, {"conflicts": 1}).startswith(
        "a second sender on the run's channels: 1 messages of the run's session"
    )


def test_strangers_are_named_but_fail_no_run(tripped):
    """What failed its check reaches no score (logs/replay.py): it is named, not judged."""
    m = _passing(tripped.metrics)
    assert verdict.strangers(m) is None
    m["link"].update(foreign_messages=2, malformed_messages=1)
    assert verdict.judge(m, {"foreign": 3}) is None
    assert verdict.strangers(m, {"foreign": 3}) == (
        "refused on the run's channels: 5 of another session, 1 malformed (docs/security.md)"
    )


def test_a_fault_run_is_judged_on_its_faults_outcomes(tripped):
    # the fault's expected trip excuses the failsafe and the disarmed steps it causes
    m = json.loads(json.dumps(tripped.metrics))
    fault = {"kind": "stall", "start_s": 1.0, "passed": True}
    m["faults"] = [fault]
    assert verdict.judge(m) is None
    fault.update(passed=False, note="no trip", trip_ms=None)
    assert verdict.judge(m) == "fault stall at 1.0 s: no trip"
