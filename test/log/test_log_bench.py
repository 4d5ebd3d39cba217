"""`omnitrack log` on logs recorded by the bench, with the real firmware in the loop."""

import csv
import json
import math

import lcm
import pytest

from log_support import ROOT, omnitrack
from omnitrack.messages import lcmtypes

SCENARIO = ROOT / "hil" / "scenarios" / "rose-paper.toml"


@pytest.fixture(scope="module")
def bench_runs(tmp_path_factory):
    runs = {}
    for controller in ("robust", "nonrobust"):
        out = tmp_path_factory.mktemp(controller)
        proc = omnitrack(
            "hil",
            "run",
            SCENARIO,
            "--controller",
            controller,
            "--plant",
            "changed",
            "--duration",
            "4",
            "--out",
            out,
            "--quiet",
        )
        assert proc.returncode == 0, proc.stderr
        runs[controller] = out
    return runs


def test_metrics_agree_with_metrics_json(bench_runs):
    for out in bench_runs.values():
        expected = json.loads((out / "metrics.json").read_text())
        proc = omnitrack("log", "metrics", "--json", out / "run.lcmlog")
        assert proc.returncode == 0, proc.stderr
        got = json.loads(proc.stdout)
        for key in ("mean_abs_error", "max_abs_error", "energy_uRu", "saturated_fraction", "steps"):
            assert key in got
        # the bench adds which firmware ran (the executable's design record); the log has the rest
        assert set(expected) - {"design"} <= set(got)
        # the link's section: the log's part of it, the bench adds the rest
        assert {k: expected["link"][k] for k in got["link"]} == got["link"]
        for key, value in expected.items():
            if key in ("design", "link"):
                continue
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                assert math.isclose(got[key], value, rel_tol=0, abs_tol=1e-9), key
            elif isinstance(value, list):
                assert all(
                    math.isclose(a, b, rel_tol=0, abs_tol=1e-9) for a, b in zip(got[key], value)
                ), key
            else:
                assert got[key] == value, key


def test_csv_export_round_trips_bench_telemetry(bench_runs, tmp_path):
    log = bench_runs["robust"] / "run.lcmlog"
    proc = omnitrack("log", "export", log, "-o", tmp_path)
    assert proc.returncode == 0, proc.stderr
    t = lcmtypes.load()
    tel_channel = next(
        e.channel for e in lcm.EventLog(str(log), "r") if e.channel.endswith("TELEMETRY")
    )
    msgs = [
        t.telemetry_t.decode(e.data)
        for e in lcm.EventLog(str(log), "r")
        if e.channel == tel_channel
    ]
    with open(tmp_path / f"{tel_channel}.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(msgs) == 4000
    for row, msg in zip(rows, msgs):
        assert int(row["seq"]) == msg.seq and float(row["time_s"]) == msg.utime / 1e6
        for field in ("x_d", "x_est", "e", "u", "u_h", "duty"):
            assert [float(row[f"{field}_{i}"]) for i in range(3)] == list(getattr(msg, field)), (
                field
            )


def test_compare_prints_side_by_side_and_overlays(bench_runs, tmp_path):
    out = tmp_path / "compare.png"
    logs = [bench_runs["robust"] / "run.lcmlog", bench_runs["nonrobust"] / "run.lcmlog"]
    proc = omnitrack("log", "compare", *logs, "--labels", "robust,nonrobust", "-o", out)
    assert proc.returncode == 0, proc.stderr
    header, *rows = proc.stdout.splitlines()
    assert header.split() == ["robust", "nonrobust"]
    mean = next(r for r in rows if r.startswith("mean_abs_error"))
    for label in ("robust", "nonrobust"):
        m = json.loads((bench_runs[label] / "metrics.json").read_text())
        assert f"{m['mean_abs_error'][0]:.6g}" in mean
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    proc = omnitrack("log", "compare", *logs, "--json")
    data = json.loads(proc.stdout)
    assert list(data) == [f"{p.parent.name}/run.lcmlog" for p in logs]
    assert [d["controller"] for d in data.values()] == ["robust", "nonrobust"]


def test_metrics_of_a_truncated_bench_log(bench_runs, tmp_path):
    data = (bench_runs["robust"] / "run.lcmlog").read_bytes()
    cut = tmp_path / "cut.lcmlog"
    cut.write_bytes(data[: len(data) // 2 + 11])
    proc = omnitrack("log", "metrics", "--json", cut)
    assert proc.returncode == 3
    assert (
        proc.stderr.count("\n") == 1
        and proc.stderr.startswith("warning: ")
        and "at byte" in proc.stderr
    )
    got = json.loads(proc.stdout)
    assert 1500 < got["steps"] < 2500  # about half of the 4000 steps were read
    full = json.loads((bench_runs["robust"] / "metrics.json").read_text())
    assert got["max_abs_error"] == full["max_abs_error"]  # the largest error is at the start
