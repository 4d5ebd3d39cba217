"""A bench run over CAN against the same run over LCM: the same physics step for step (the
plant's true state, byte for byte), the same bridge commands, the same score (the replay's) and
other link facts; and the files a CAN run writes."""

import json
import math
import subprocess
import sys

import can
import lcm
import pytest
from can_support import ROOT

from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.messages import lcmtypes

DURATION_S = 10.0


def run(scenario, link, out):
    req = Request(
        scenario=load_scenario(ROOT / "hil" / "scenarios" / f"{scenario}.toml"),
        controller="robust",
        plant="changed",
        out_dir=out,
        duration_s=DURATION_S,
        transport=link,
        plot=False,
    )
    result = bench.run(req)
    assert result.metrics is not None, result.message
    return result


def channels(out):
    found: dict[str, list[bytes]] = {}
    for e in lcm.EventLog(str(out / "run.lcmlog"), "r"):
        found.setdefault(e.channel.split("_", 1)[1], []).append(e.data)
    return found


@pytest.fixture(scope="module", params=["circle", "rose-feasible", "circle-timescaled"])
def pair(request, tmp_path_factory):
    base = tmp_path_factory.mktemp(request.param)
    return (
        request.param,
        run(request.param, "lcm", base / "lcm"),
        run(request.param, "can", base / "can"),
    )


def test_the_same_physics_and_commands_over_either_link(pair):
    name, a, b = pair
    ca, cb = channels(a.out_dir), channels(b.out_dir)
    steps = int(DURATION_S * 1000)
    assert len(ca["PLANT"]) == len(cb["PLANT"]) == steps + 1
    types = lcmtypes.load()

    # the plant applied the same input at every step: its true states are identical, but for
    # the session each run draws
    def unsessioned(msgs):
        out = []
        for m in map(types.plant_state_t.decode, msgs):
            m.session = 0
            out.append(m.encode())
        return out

    assert unsessioned(ca["PLANT"]) == unsessioned(cb["PLANT"])

    def applied(msgs):
        out = []
        for m in map(types.actuators_t.decode, msgs):
            out.append((m.seq, tuple(m.pwm_compare), tuple(m.direction), m.status))
        return out

    assert applied(ca["ACTUATORS"]) == applied(cb["ACTUATORS"])
    assert len(ca["ACTUATORS"]) == steps


def test_the_same_score_and_the_slow_telemetry_a_cross_check(pair):
    """The score is the replay's (logs/replay.py): bit for bit the same over either link, though
    CAN carries X_d, u and the path clock only every tenth step; the link's facts differ."""
    name, a, b = pair
    ma, mb = dict(a.metrics), dict(b.metrics)
    link_a, link_b = ma.pop("link"), mb.pop("link")
    assert ma == mb
    assert (link_a["name"], link_b["name"]) == ("lcm", "can") and "can" in link_b
    assert ma["back_to_back"]["differ"] == 0 and ma["back_to_back"]["steps"] == 10000
    assert ma["theorem1"]["lhs"] is not None  # every step's X_d, on CAN too
    assert (ma["time_lag_s"] > 0.1) == (name == "circle-timescaled"), ma["time_lag_s"]
    # the lag CAN's slow telemetry carries is the firmware's on the same step, to the microsecond
    types = lcmtypes.load()

    def lags(out):
        tel = map(types.telemetry_t.decode, channels(out)["TELEMETRY"])
        return {m.seq: m.time_lag for m in tel if math.isfinite(m.time_lag)}

    full, slow = lags(a.out_dir), lags(b.out_dir)
    assert sorted(slow) == [k for k in sorted(full) if k % 10 == 0]
    assert all(slow[k] == full[k] for k in slow)
    assert ma["time_lag_s"] == full[max(full)]


def test_a_can_run_writes_its_frames_as_a_candump_log(pair):
    name, a, b = pair
    log = b.out_dir / "run.can.log"
    frames = list(can.LogReader(str(log)))
    bridges = [f for f in frames if f.arbitration_id == (1 << 5) | 3]
    assert len(bridges) == int(DURATION_S * 1000)
    assert not (a.out_dir / "run.can.log").exists()


def omnitrack(*args):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


def test_log_tools_read_a_can_log(pair):
    name, a, b = pair
    res = omnitrack("log", "info", b.out_dir / "run.can.log", "--json")
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    counts = {c["channel"]: c["count"] for c in info["channels"]}
    assert counts["can/1/BRIDGES"] == int(DURATION_S * 1000)
    # the decoded LCM log of a CAN run reads like an LCM run's
    res = omnitrack("log", "metrics", b.out_dir / "run.lcmlog", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["steps"] == b.metrics["steps"]


# The export does not depend on the path: one scenario, the one with every kind of frame.
@pytest.mark.parametrize("pair", ["circle-timescaled"], indirect=True)
def test_mcap_export_round_trips(pair, tmp_path):
    from mcap.reader import make_reader

    name, a, b = pair
    out = tmp_path / "run.mcap"
    res = omnitrack("log", "export", a.out_dir / "run.lcmlog", "--format", "mcap", "-o", out)
    assert res.returncode == 0, res.stderr
    types = {
        t.cls._get_packed_fingerprint(): t
        for t in __import__("omnitrack.messages.registry", fromlist=["known_types"])
        .known_types()
        .values()
    }
    source = [
        (e.channel, e.timestamp, types[e.data[:8]].decode(e.data))
        for e in lcm.EventLog(str(a.out_dir / "run.lcmlog"), "r")
    ]
    with open(out, "rb") as f:
        read = [
            (ch.topic, msg.log_time, json.loads(msg.data))
            for _, ch, msg in make_reader(f).iter_messages(log_time_order=False)
        ]
    poses = [r for r in read if r[0].startswith("/pose/")]
    read = [r for r in read if not r[0].startswith("/pose/")]
    assert len(read) == len(source)
    for (ch, ts, msg), (topic, log_ns, data) in zip(source, read):
        assert topic == ch and log_ns == ts * 1000
        for field in msg.__slots__:
            want = getattr(msg, field)
            got = data[field]
            flat_w = list(_flatten(want))
            flat_g = list(_flatten(got))
            assert len(flat_w) == len(flat_g), field
            for w, g in zip(flat_w, flat_g):
                assert (g is None and isinstance(w, float) and not math.isfinite(w)) or g == w, (
                    field
                )
    assert {p[0] for p in poses} == {"/pose/true", "/pose/estimate", "/pose/desired"}
    # CAN logs convert too, decoded with the DBC
    res = omnitrack(
        "log", "export", b.out_dir / "run.can.log", "--format", "mcap", "-o", tmp_path / "c.mcap"
    )
    assert res.returncode == 0, res.stderr


def _flatten(v):
    if isinstance(v, (list, tuple)):
        for x in v:
            yield from _flatten(x)
    else:
        yield v
