"""Messages whose fingerprint is right and whose body is not (cut short, too long, another type's
on the channel, a count field past the end): the log tools count them, skip them and warn once;
the bench's readers of a run's log (metrics, fault outcomes) skip them too, also when a forger
puts them on a SIL run's bus; and a channel of no known type reaches the MCAP as raw bytes."""

import base64
import json
import time

import lcm
import pytest
from bus_attack import run_under_attack
from mcap.reader import make_reader
from reference_scorer import RunLog

from hostile_support import omnitrack_here
from log_support import ROOT
from omnitrack.hil import bench
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import verdict
from omnitrack.logs.outcome import outcomes
from omnitrack.messages import lcmtypes
from omnitrack.messages.registry import MalformedMessage, decode_exact

STEPS = 50


def _messages(k):
    t = lcmtypes.load()
    tel = t.telemetry_t()
    tel.utime, tel.seq = k * 1000, k
    tel.x_d = tel.x_est = [0.1 * k, 0.0, 0.0]
    p = t.plant_state_t()
    p.utime, p.seq = k * 1000 + 1000, k
    a = t.actuators_t()
    a.utime, a.seq = k * 1000, k
    return [("R_TELEMETRY", tel.encode()), ("R_PLANT", p.encode()), ("R_ACTUATORS", a.encode())]


def _bench_info(path_segments: bytes | None = None) -> bytes:
    b = lcmtypes.load().bench_info_t()
    b.scenario, b.controller, b.plant, b.steps, b.control_period_s = "x", "robust", "p", STEPS, 1e-3
    data = b.encode()
    # path_segments is the last field before the (empty) path arrays
    return data if path_segments is None else data[:-4] + path_segments


def hostile_log(path, extra):
    """STEPS steps of telemetry, plant state and actuators; `extra` events after step 10."""
    log = lcm.EventLog(str(path), "w", overwrite=True)
    log.write_event(1, "R_BENCH", _bench_info())
    for k in range(STEPS):
        for channel, data in _messages(k):
            log.write_event(k * 1000 + 10, channel, data)
        if k == 10:
            for channel, data in extra:
                log.write_event(k * 1000 + 20, channel, data)
    log.close()
    return path


def _tel():
    return _messages(0)[0][1]


CASES = {
    "short": [("R_TELEMETRY", _tel()[:20])],
    "fingerprint-only": [("R_PLANT", _messages(0)[1][1][:8])],
    "long": [("R_TELEMETRY", _tel() + b"\0\0")],
    "other-type": [("R_TELEMETRY", _messages(0)[1][1])],
    "short-actuators": [("R_ACTUATORS", _messages(0)[2][1][:30])],
    "segments-huge": [("R_BENCH", _bench_info(b"\x7f\xff\xff\xff"))],
    "segments-negative": [("R_BENCH", _bench_info(b"\xff\xff\xff\xff"))],
    "short-bench": [("R_BENCH", _bench_info()[:40])],
}


def test_decode_exact_refuses_every_wrong_body():
    t = lcmtypes.load()
    for cls, data in ((t.telemetry_t, _tel()), (t.bench_info_t, _bench_info())):
        decode_exact(cls, data)
        for bad in (data[:-1], data + b"\0", data[:8], b"", b"\0" * len(data)):
            with pytest.raises(MalformedMessage):
                decode_exact(cls, bad)
    for tail in (b"\x7f\xff\xff\xff", b"\xff\xff\xff\xff", b"\x00\x00\x10\x00"):
        with pytest.raises(MalformedMessage):
            decode_exact(t.bench_info_t, _bench_info(tail))


@pytest.mark.parametrize("case", list(CASES))
def test_log_tools_skip_and_count_malformed_messages(tmp_path, case):
    log = hostile_log(tmp_path / "m.lcmlog", CASES[case])
    channel = CASES[case][0][0]

    status, out, err = omnitrack_here("log", "info", "--json", log)
    assert status == 0, err
    by = {c["channel"]: c for c in json.loads(out)["channels"]}
    assert by[channel]["malformed"] == 1
    assert err.count("warning: ") == 1 and "1 message whose body is wrong for its type" in err, err

    status, out, err = omnitrack_here("log", "export", log, "-o", tmp_path / "csv")
    assert status == 0 and err.count("warning: ") == 1 and channel in err, err
    rows = (tmp_path / "csv" / f"{channel}.csv").read_text().count("\n") - 1
    assert rows == by[channel]["count"] - 1

    status, out, err = omnitrack_here(
        "log", "export", log, "--format", "mcap", "-o", tmp_path / "m.mcap"
    )
    assert status == 0 and err.count("warning: ") == 1, err
    with open(tmp_path / "m.mcap", "rb") as f:
        counts: dict[str, int] = {}
        for _, ch, _ in make_reader(f).iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
    assert counts[channel] == by[channel]["count"] - 1

    status, out, err = omnitrack_here("log", "plot", log, "-o", tmp_path / "p.png")
    assert "Traceback" not in err and "internal error" not in err, err

    run = RunLog(log)
    steps = list(run.steps())
    # RunLog tells messages apart by fingerprint: another type's on the channel is that type's
    assert run.malformed.count == (0 if case == "other-type" else 1)
    assert len(steps) == STEPS
    assert outcomes(log, [], 4096) == []


def test_a_channel_of_unknown_type_is_carried_raw_in_mcap(tmp_path):
    mystery = b"\x01\x02\x03\x04\x05\x06\x07\x08payload\xff"
    log = hostile_log(tmp_path / "u.lcmlog", [("R_MYSTERY", mystery)])
    status, _, err = omnitrack_here(
        "log", "export", log, "--format", "mcap", "-o", tmp_path / "u.mcap"
    )
    assert status == 0 and "R_MYSTERY has an unknown type; written as raw bytes" in err, err
    with open(tmp_path / "u.mcap", "rb") as f:
        raw = [
            (schema.name, json.loads(msg.data))
            for schema, ch, msg in make_reader(f).iter_messages()
            if ch.topic == "R_MYSTERY"
        ]
    assert raw == [("omnitrack.raw", {"data": base64.b64encode(mystery).decode()})]


def test_event_times_mcap_cannot_hold_are_skipped_with_a_warning(tmp_path):
    log = lcm.EventLog(str(tmp_path / "t.lcmlog"), "w", overwrite=True)
    for k in range(5):
        log.write_event(k, "R_TELEMETRY", _tel())
    log.write_event(-5, "R_TELEMETRY", _tel())
    log.close()
    status, out, err = omnitrack_here(
        "log", "export", tmp_path / "t.lcmlog", "--format", "mcap", "-o", tmp_path / "t.mcap"
    )
    assert status == 0 and "1 events at a log time MCAP cannot hold" in err, err
    assert out.startswith("15 messages on 3 topics")  # with the two poses of each


def test_short_bodies_on_a_sil_runs_bus_do_not_stop_the_bench(tmp_path):
    t = lcmtypes.load()
    kinds = {
        "BENCH": t.bench_info_t,
        "RUN": t.run_control_t,
        "PATH": t.path_t,
        "SENSORS": t.sensors_t,
        "ACTUATORS": t.actuators_t,
        "TELEMETRY": t.telemetry_t,
        "PLANT": t.plant_state_t,
        "FAULT": t.fault_t,
    }

    def forger(url, prefix, done):
        lc = lcm.LCM(url)
        while not done.is_set():
            for name, cls in kinds.items():
                lc.publish(prefix + name, cls._get_packed_fingerprint() + b"\0" * 9)
            time.sleep(0.002)

    result = run_under_attack(
        bench.Request(
            scenario=load_scenario(ROOT / "hil" / "scenarios" / "circle.toml"),
            controller="robust",
            plant="changed",
            out_dir=tmp_path / "sil",
            duration_s=2.0,
            transport="sil",
            plot=False,
            pace=1,
        ),
        forger,
    )
    assert result.metrics is not None, result.message
    # scored, and ok: none of it reached the score, but the run's line names it
    assert result.metrics["link"]["malformed_messages"] > 0 and result.metrics["ok"]
    assert result.ok and " malformed (docs/security.md)" in verdict.strangers(result.metrics)
    status, _, err = omnitrack_here("log", "metrics", tmp_path / "sil" / "run.lcmlog")
    assert status == 0, err
