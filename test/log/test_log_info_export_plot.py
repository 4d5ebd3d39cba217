"""`omnitrack log info|export|plot` against logs whose content the test knows."""

import csv
import json
import math

import lcm
import numpy as np
import pyarrow.parquet as pq

from log_support import omnitrack, write_log
from omnitrack.logs import plot, series
from omnitrack.messages import lcmtypes


def decoded(log, channel, type_name):
    cls = getattr(lcmtypes.load(), type_name)
    return [cls.decode(e.data) for e in lcm.EventLog(str(log), "r") if e.channel == channel]


def test_info_counts_gaps_and_reordering(tmp_path):
    log = write_log(tmp_path / "g.lcmlog", steps=400, skip={100, 101, 102, 250}, reorder={300})
    proc = omnitrack("log", "info", "--json", log)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    by = {c["channel"]: c for c in info["channels"]}
    assert set(by) == {"R_SENSORS", "R_TELEMETRY", "R_PLANT"}
    for c in by.values():
        assert c["count"] == 396
        assert c["missing_seq"] == 4 + 1  # 100-102, 250, and 300 arrives after 301
        assert [tuple(g) for g in c["gaps"][:2]] == [(99, 103), (249, 251)]
        assert c["out_of_order"] == 1
        assert math.isclose(c["rate_hz"], 395 / 0.399, rel_tol=1e-9)
    assert by["R_TELEMETRY"]["type"] == "telemetry_t" and by["R_PLANT"]["type"] == "plant_state_t"
    assert math.isclose(info["duration_s"], 0.399, rel_tol=1e-9)
    text = omnitrack("log", "info", log).stdout
    assert "5 missing, 1 out of order" in text


def test_csv_export_round_trips_telemetry(synthetic_log, tmp_path):
    proc = omnitrack("log", "export", synthetic_log, "-o", tmp_path / "csv")
    assert proc.returncode == 0, proc.stderr
    with open(tmp_path / "csv" / "R_TELEMETRY.csv") as f:
        rows = list(csv.DictReader(f))
    msgs = decoded(synthetic_log, "R_TELEMETRY", "telemetry_t")
    assert len(rows) == len(msgs) == 1000
    for row, msg in zip(rows, msgs):
        assert float(row["time_s"]) == msg.utime / 1e6
        assert int(row["seq"]) == msg.seq
        for field in ("x_d", "e", "u", "duty"):
            assert [float(row[f"{field}_{i}"]) for i in range(3)] == list(getattr(msg, field))


def test_parquet_export_round_trips_plant(synthetic_log, tmp_path):
    proc = omnitrack("log", "export", synthetic_log, "--format", "parquet", "-o", tmp_path / "pq")
    assert proc.returncode == 0, proc.stderr
    table = pq.read_table(tmp_path / "pq" / "R_PLANT.parquet").to_pydict()
    msgs = decoded(synthetic_log, "R_PLANT", "plant_state_t")
    assert table["seq"] == [m.seq for m in msgs]
    assert table["x_0"] == [m.x[0] for m in msgs] and table["x_1"] == [m.x[1] for m in msgs]


def test_plot_is_png_of_expected_size(synthetic_log, tmp_path):
    out = tmp_path / "run.png"
    proc = omnitrack("log", "plot", synthetic_log, "-o", out)
    assert proc.returncode == 0, proc.stderr
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (1200, 900)
    svg = tmp_path / "run.svg"
    assert omnitrack("log", "plot", synthetic_log, "-o", svg).returncode == 0
    assert svg.read_text().lstrip().startswith("<?xml") and "<svg" in svg.read_text()


def test_plotted_data_equals_log(synthetic_log):
    data, _ = series.collect(synthetic_log, t0=0.2, t1=0.7)
    fig = plot.tracking_figure(data, "t")
    tel = [
        m
        for m in decoded(synthetic_log, "R_TELEMETRY", "telemetry_t")
        if 0.2 <= m.utime / 1e6 <= 0.7
    ]
    pl = [
        m for m in decoded(synthetic_log, "R_PLANT", "plant_state_t") if 0.2 <= m.utime / 1e6 <= 0.7
    ]
    lines = {ln.get_label(): ln.get_xydata() for ax in fig.axes for ln in ax.lines}
    np.testing.assert_array_equal(lines["desired (R_TELEMETRY)"], [m.x_d[:2] for m in tel])
    np.testing.assert_array_equal(lines["actual (R_PLANT)"], [m.x[:2] for m in pl])
    np.testing.assert_array_equal(
        lines["e_y (R_TELEMETRY)"], [(m.utime / 1e6, m.e[1]) for m in tel]
    )
    np.testing.assert_array_equal(lines["u2 (R_TELEMETRY)"], [(m.utime / 1e6, m.u[1]) for m in tel])


def test_plot_channel_selection(synthetic_log, tmp_path):
    data, _ = series.collect(synthetic_log, channels={"R_TELEMETRY"})
    assert set(data) == {"R_TELEMETRY"}
    proc = omnitrack("log", "plot", synthetic_log, "-o", tmp_path / "p.png", "--channels", "NOPE")
    assert proc.returncode == 2 and "NOPE" in proc.stderr
