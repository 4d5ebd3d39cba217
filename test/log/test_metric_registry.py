"""The registry of metrics (omnitrack.logs.metric_registry): each metric on a run made by hand
against its value worked out by hand; the registry against the keys of metrics.json that bench
runs write; the campaign's reductions, table and limits taken from it; docs/metrics.md as the
registry writes it."""

import math
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from log_support import ROOT
from omnitrack.campaign import engine, spec
from omnitrack.hil import bench
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import metric_registry, metrics, theorem1
from omnitrack.logs.malformed import Malformed
from omnitrack.logs.run_record import RunRecord
from omnitrack.messages import lcmtypes, protocol

H = 0.01  # the control period of the run made by hand, s
NAN = math.nan


def _run(x_d, x, u, status, unsolicited=(), **info):
    """A run of len(x) steps from its arrays; the rest of each message is zero."""
    t = lcmtypes.load()
    n = len(x)
    tel = np.zeros(n, dtype=lcmtypes.record_dtype(t.telemetry_t))
    plant = np.zeros(n, dtype=lcmtypes.record_dtype(t.plant_state_t))
    tel["seq"] = plant["seq"] = np.arange(n)
    tel["x_d"], plant["x"], tel["u"], tel["status"] = x_d, x, u, status
    tel["duty"] = [0.5, 0.0, 0.0]  # d^T R d = 0.25 at R = diag(1, 2, 3)
    tel["u_h"] = [0.0, 1.0, 0.0]  # u_h^T R u_h = 2
    tel["time_lag"] = [0.0, 0.1] + [NAN] * (n - 2)
    plant["energy_electrical_j"][-1] = 7.5
    act = np.zeros(len(unsolicited), dtype=lcmtypes.record_dtype(t.actuators_t))
    for i, (utime, bits) in enumerate(unsolicited):
        act[i]["seq"], act[i]["utime"], act[i]["status"] = -1, utime, bits
    fields = dict(
        scenario="by-hand",
        controller="robust",
        plant="changed",
        seed=5,
        steps=n + 1,  # one step lost
        control_period_s=H,
        u_limit=1.0,
        r_weight=[[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]],
        divergence_error_m=3.0,
        has_door=1,
        door_centre=[0.0, 0.0],
        door_heading=0.0,
        door_depth_m=1.0,
        door_width_m=1.0,
        robot_width_m=0.6,
        trajectory=-1,  # no path the log describes: no path error
    )
    fields.update(info)
    return RunRecord(
        info=SimpleNamespace(**fields),
        telemetry=tel,
        plant=plant,
        utime=np.arange(n, dtype=np.int64) * 10_000,  # 10 ms a step on the logger's clock
        final_plant=plant.view(np.recarray)[-1],
        unsolicited=act,
        foreign=2,
        conflicts=1,
        malformed=Malformed("by-hand.lcmlog"),
        info_first=True,
        types=t,
    )


# Four steps; the third carries neither X_d nor u (as CAN's fast telemetry): it is not sampled.
X = [[0.0, 0.1, -3.0], [0.2, -0.15, -3.0], [5.0, 5.0, 0.0], [0.4, 0.05, -3.0]]
E_X = [0.1, 0.2, NAN, 0.6]
X_D = [[x[0] + ex, x[1] - 0.4, 3.0] for x, ex in zip(X, E_X)]
X_D[2] = [NAN] * 3
U = [[0.2, 0.0, 0.0], [-1.5, 0.0, 0.0], [NAN] * 3, [0.0, 1.0 + 5e-7, 0.0]]


def _score(run):
    return metrics.score(run, "by-hand.lcmlog", design_unknown="made by hand")


def test_each_metric_of_a_run_made_by_hand():
    fault_link = protocol.STATUS_FAILSAFE | protocol.STATUS_FAULT_LINK
    status = [0, protocol.STATUS_DISARMED | protocol.STATUS_ERR_ENCODER, 0, fault_link]
    stall = protocol.STATUS_FAILSAFE | protocol.STATUS_FAULT_STALL
    m = _score(_run(X_D, X, U, status, unsolicited=[(100, 0), (12_345, stall)]))
    assert (m["steps"], m["expected_steps"], m["missing_steps"]) == (4, 5, 1)
    assert m["simulated_s"] == 4 * H
    # |e| over the three sampled steps; theta's 3 - (-3) = 6 rad wraps to 6 - 2 pi
    assert m["mean_abs_error"] == pytest.approx([0.3, 0.4, 2 * math.pi - 6], rel=1e-12)
    assert m["max_abs_error"] == pytest.approx([0.6, 0.4, 2 * math.pi - 6], rel=1e-12)
    assert m["mean_position_error_m"] == pytest.approx(0.5, rel=1e-12)  # 3-4-5
    assert m["max_position_error_m"] == pytest.approx(math.hypot(0.6, 0.4), rel=1e-12)
    # int d^T R d dt and int u_h^T R u_h dt over four steps of H, the unsampled one included
    assert m["energy_uRu"] == pytest.approx(4 * H * 0.25, rel=1e-12)
    assert m["energy_uhRuh"] == pytest.approx(4 * H * 2.0, rel=1e-12)
    assert m["energy_electrical_J"] == 7.5
    # of three steps with u: |u| 1.5 saturates, 1 + 5e-7 is within the 1e-6 of a Q11.20 LSB
    assert m["saturated_fraction"] == pytest.approx(1 / 3, rel=1e-15)
    assert m["peak_abs_u"] == 1.5
    assert not m["diverged"] and m["divergence_error_m"] == 3.0
    assert m["disarmed_steps"] == 1
    assert m["status_errors"] == protocol.STATUS_ERR_ENCODER & protocol.STATUS_ERR_MASK
    assert m["link"]["realtime_factor"] == pytest.approx(1.0, rel=1e-12)  # 3 periods in 30 ms
    assert m["mean_path_error_m"] is None and m["max_path_error_m"] is None
    assert m["off_path"] is False
    assert m["time_lag_s"] == 0.1  # the last step that carried it
    # three steps within the frame's depth, |lateral| at most 0.15 against (1.0 - 0.6) / 2
    assert m["door"] == {
        "max_path_error_m": 0.15,
        "clearance_m": pytest.approx(0.2, rel=1e-12),
        "steps_in_frame": 3,
        "passes": True,
    }
    # the safe state at step 3 (a lost link), and the supervisor's unsolicited one (a stall)
    assert m["failsafe"] == {
        "tripped": True,
        "first_step": 3,
        "unsolicited_utime_us": 12_345,
        "causes": protocol.STATUS_FAULT_LINK | protocol.STATUS_FAULT_STALL,
    }
    assert m["theorem1"] == theorem1.not_evaluated("made by hand")
    link = m["link"]
    assert (link["foreign_messages"], link["conflicting_messages"]) == (2, 1)
    assert (link["malformed_messages"], link["foreign_reported_steps"]) == (0, 0)
    assert m["ok"] is False  # a second sender


def test_a_run_with_a_non_finite_pose_has_diverged_and_one_without_a_door_has_no_door_key():
    x = [list(p) for p in X]
    x[2][0] = math.inf  # an unsampled step's true pose counts too
    m = _score(_run(X_D, x, U, [0] * 4, has_door=0))
    assert m["diverged"] and "door" not in m
    assert m["failsafe"] == {
        "tripped": False,
        "first_step": None,
        "unsolicited_utime_us": None,
        "causes": 0,
    }


def _top_level(names_of):
    """The registry's names as metrics.json's top level has them: the link's in one section."""
    out: list = []
    for x in metric_registry.METRICS:
        if x.name in names_of:
            name = metric_registry.LINK if x.link else x.name
            if name not in out:
                out.append(name)
    return out


def test_a_run_s_keys_are_the_registry_s_in_its_order():
    m = _score(_run(X_D, X, U, [0] * 4))
    computed = [x.name for x in metric_registry.METRICS if x.compute is not None]
    computed.remove("back_to_back")  # a replayed run's
    assert list(m) == _top_level(computed)
    assert list(m["link"]) == [x.name for x in metric_registry.METRICS if x.link and x.compute]
    by_bench = [x.name for x in metric_registry.METRICS if x.compute is None]
    assert by_bench == ["faults", "name", "wall_s", "stale_commands", "plant_saw", "can", "design"]
    assert len(metric_registry.BY_NAME) == len(metric_registry.METRICS), "a name twice"
    for metric in metric_registry.METRICS:
        assert metric.campaign in metric_registry.REDUCTIONS, metric.name
        for module in metric.by:
            assert (ROOT / "host" / "omnitrack" / module).is_file(), metric.name
        if metric.keys and not metric.link and isinstance(m.get(metric.name), dict):
            assert tuple(m[metric.name]) == metric.keys, metric.name


def _sil_run(tmp_path, name, duration_s):
    result = bench.run(
        bench.Request(
            scenario=load_scenario(ROOT / "hil" / "scenarios" / f"{name}.toml"),
            controller="robust",
            plant="changed",
            out_dir=tmp_path / name,
            duration_s=duration_s,
            transport="sil",
            plot=False,
        )
    )
    assert result.metrics is not None, result.message
    return result.metrics


def test_the_registry_covers_exactly_the_keys_bench_runs_write(tmp_path):
    """A door run has every key but faults; a fault run every key but door; a SIL run's link
    section every key but CAN's."""
    names = {m.name for m in metric_registry.METRICS if not m.link} | {metric_registry.LINK}
    link = {m.name for m in metric_registry.METRICS if m.link}
    door = _sil_run(tmp_path, "doorway", 2.0)
    assert set(door) == names - {"faults"}
    assert set(door["link"]) == link - {"can"}
    assert set(door["link"]["plant_saw"]) == set(metric_registry.BY_NAME["plant_saw"].keys)
    assert set(_sil_run(tmp_path, "faults-restart", None)) == names - {"door"}


def test_the_campaign_reduces_and_shows_the_registry_s_columns():
    rows = [
        {
            "run_id": f"r{i}",
            "scenario": "hil/scenarios/circle.toml",
            "controller": "robust",
            "plant": "changed",
            "seed": 3,
            "link": "sil",
            "status": "ok",
            "m.steps": 10 + i,
            "m.diverged": i == 1,
            "m.seed": 3,  # a "none" metric: not reduced
            "m.theorem1.lhs": float(i),  # a group's numeric key
            "m.not_a_metric": 1.0,  # a column no metric has
        }
        for i in range(3)
    ]
    entry = engine.summarize(rows)["controllers"]["robust"]
    assert set(entry["metrics"]) == {"steps", "theorem1.lhs"}
    assert entry["metrics"]["steps"]["max"] == 12.0
    assert entry["diverged"] == 1  # "count"
    assert engine.SHOWN == (
        "mean_position_error_m",
        "max_position_error_m",
        "mean_abs_error.theta",
        "energy_uRu",
        "saturated_fraction",
    )
    columns = {c for m in metric_registry.METRICS for c in m.columns()}
    assert set(engine.SHOWN) <= columns and set(spec.LIMIT_METRICS) <= columns
    assert "mean_abs_error.theta" in spec.LIMIT_METRICS and "steps" not in spec.LIMIT_METRICS


def test_the_committed_metrics_doc_is_the_registry_s():
    doc = ROOT / "docs" / "metrics.md"
    assert doc.read_text() == metric_registry.markdown(), (
        "docs/metrics.md differs from the registry: run scripts/gen_metrics_doc.py"
    )
    for m in metric_registry.METRICS:
        assert f"| `{m.key}`" in doc.read_text()


def test_the_doc_generator_writes_the_registry_s_table(tmp_path):
    out = tmp_path / "metrics.md"
    script = ROOT / "scripts" / "gen_metrics_doc.py"
    proc = subprocess.run([sys.executable, script, out], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == metric_registry.markdown()
    proc = subprocess.run([sys.executable, script, tmp_path / "no" / "x.md", "extra"])
    assert proc.returncode == 2
