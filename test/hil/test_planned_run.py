"""A run on a timing plan (`hil run --plan`): the firmware's path clock follows the plan's rates,
the same on every link that carries a plan, and as the plan's own table predicts; a plan that
is not whole, or not for the scenario, is refused before the run."""

import json
import re

import numpy as np
import pytest

import hil_support
from hil_support import SCENARIOS, hil_cli
from omnitrack.errors import InputError
from omnitrack.hil.scenario import load_scenario
from omnitrack.messages import plan_message, protocol

DURATION = "6"


@pytest.fixture(scope="module")
def circle_plan(tmp_path_factory):
    return hil_support.circle_plan(tmp_path_factory.mktemp("plan"))


def _run(tmp_path, plan, link, *extra):
    out = tmp_path / link
    proc = hil_cli(
        "run", SCENARIOS / "circle.toml", "--link", link, "--duration", DURATION,
        "--plan", plan, "--out", out, *extra,
    )  # fmt: skip
    return proc, out


def _score(out):
    m = json.loads((out / "metrics.json").read_text())
    m.pop("link")
    return m


def test_a_planned_run_scores_the_same_over_sil_lcm_and_can(tmp_path, circle_plan):
    runs = {}
    for link in ("sil", "lcm", "can"):
        proc, out = _run(tmp_path, circle_plan, link)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        runs[link] = _score(out)
    assert runs["sil"] == runs["lcm"] == runs["can"]
    assert runs["sil"]["back_to_back"]["differ"] == 0


def _predicted_lag_s(plan_dir, duration_s):
    """The path clock's lag after duration_s on the plan alone, in double precision: tau' =
    r(tau), r the table's linear interpolation, never below the clock's slowest rate (1/16)."""
    table = json.loads((plan_dir / "plan.json").read_text())["timing_table"]
    knots = np.arange(len(table["rates_q14"])) * table["knot_us"] * 1e-6
    rates = np.asarray(table["rates_q14"], dtype=float) / protocol.PLAN_RATE_ONE
    tau, dt = 0.0, 1e-3
    rate = max(1 / 16, float(np.interp(0.0, knots, rates)))
    for _ in range(round(duration_s / dt)):
        nxt = max(1 / 16, float(np.interp(tau + dt, knots, rates)))
        tau += (rate + nxt) / 2 * dt
        rate = nxt
    return duration_s - tau


def test_the_path_clock_is_as_late_as_the_plan_makes_it(tmp_path, circle_plan):
    proc, out = _run(tmp_path, circle_plan, "sil")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lag = json.loads((out / "metrics.json").read_text())["time_lag_s"]
    predicted = _predicted_lag_s(circle_plan, float(DURATION))
    assert predicted > 0.5  # the plan starts the circle from rest: it is behind
    assert abs(lag - predicted) < 0.01 * float(DURATION), (lag, predicted)


def _tampered(tmp_path, circle_plan, change):
    plan = json.loads((circle_plan / "plan.json").read_text())
    change(plan)
    path = tmp_path / "bad" / "plan.json"
    path.parent.mkdir()
    path.write_text(json.dumps(plan))
    return path.parent


@pytest.mark.parametrize(
    "change,why",
    [
        (lambda p: p["timing_table"]["rates_q14"].__setitem__(5, 3), "the rates' CRC-32 is"),
        (lambda p: p["timing_table"].__setitem__("knot_us", 10), "timing_table.knot_us: 1000.."),
        (lambda p: p["timing_table"].__setitem__("rates_q14", [1] * 2000), "a list of 2..1024"),
        (lambda p: p["timing_table"]["rates_q14"].__setitem__(0, 99999), "rates_q14[0]"),
        (lambda p: p.__setitem__("path", "rose"), "planned for a rose path"),
        (lambda p: p.__setitem__("timing_table", []), "timing_table: missing"),
    ],
)
def test_a_bad_plan_is_refused(tmp_path, circle_plan, change, why):
    bad = _tampered(tmp_path, circle_plan, change)
    with pytest.raises(InputError, match=re.escape(why)):
        plan_message.check_for(
            plan_message.load_plan(bad), load_scenario(SCENARIOS / "circle.toml")
        )


def test_a_bad_plan_gets_one_line_and_exit_2_before_the_run(tmp_path, circle_plan):
    bad = _tampered(
        tmp_path, circle_plan, lambda p: p["timing_table"]["rates_q14"].__setitem__(5, 3)
    )
    proc, out = _run(tmp_path, bad, "sil")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "the rates' CRC-32 is" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (out / "metrics.json").exists()


def _moved(log, out, moves):
    """The log `log` rewritten to `out` with the session's first PLAN and RUN taken out and put
    back after the SENSORS of the steps `moves` names ({"PLAN": k, "RUN": k}), as a plant whose
    LCM socket fell behind the bus would have logged them."""
    import lcm

    events = [(e.timestamp, e.channel, e.data) for e in lcm.EventLog(str(log), "r")]
    first = {}
    for i, (_, channel, _) in enumerate(events):
        kind = channel.rsplit("_", 1)[-1]
        if kind in moves and kind not in first:
            first[kind] = i
    assert set(first) == set(moves)
    w = lcm.EventLog(str(out), "w", overwrite=True)
    step = 0
    for i, event in enumerate(events):
        if i in first.values():
            continue
        w.write_event(*event)
        if event[1].endswith("_SENSORS"):
            step += 1
            for kind in sorted(moves, key=lambda k: k != "PLAN"):  # the bench's order
                if moves[kind] == step:
                    w.write_event(event[0], *events[first[kind]][1:])
    w.close()


@pytest.mark.parametrize(
    "moves", [{"PLAN": 42, "RUN": 42}, {"RUN": 42, "PLAN": 100}], ids=["both-late", "plan-later"]
)
def test_a_configuration_logged_late_replays_as_the_firmware_held_it(tmp_path, circle_plan, moves):
    """The plant steps once the firmware reports holding the plan, but it may read the bench's
    PLAN and RUN from its own socket only steps later (seen on a loaded machine over CAN): the
    replay still takes them as the firmware held them at step 0, and scores the run as it was."""
    proc, out = _run(tmp_path, circle_plan, "sil")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    moved = tmp_path / "moved.lcmlog"
    _moved(out / "run.lcmlog", moved, moves)
    scores = []
    for log in (out / "run.lcmlog", moved):
        got = hil_support.omnitrack_cli("log", "metrics", "--json", log)
        assert got.returncode == 0, got.stderr
        scores.append(json.loads(got.stdout))
    assert scores[1]["back_to_back"] == scores[0]["back_to_back"]
    assert scores[0]["back_to_back"]["differ"] == 0 and scores[0]["back_to_back"]["host_only"] == 0
    assert scores[1] == scores[0]
