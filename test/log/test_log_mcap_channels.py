"""The MCAP export carries every channel that `log info` lists, with as many messages, for every
kind of log a run leaves: the LCM log of a run over LCM and of one over CAN, the CAN run's
candump log, and the same frames written as ASC and BLF by python-can's writers."""

import json

import can
import pytest
from mcap.reader import make_reader

from hostile_support import omnitrack_here
from log_support import ROOT
from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario

LOGS = ("lcm/run.lcmlog", "can/run.lcmlog", "can/run.can.log", "can/frames.asc", "can/frames.blf")
# what a CAN run's bench sends, which the export once lost (its CRCs fold in the run's session)
BENCH_FRAMES = ("SENSORS", "CONFIG_A", "CONFIG_B", "CONFIG_C", "CONFIG_D", "ARM", "SESSION")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    for link in ("lcm", "can"):
        result = bench.run(
            Request(
                scenario=load_scenario(ROOT / "hil" / "scenarios" / "circle.toml"),
                controller="robust",
                plant="changed",
                out_dir=base / link,
                duration_s=1.0,
                transport=link,
                plot=False,
            )
        )
        assert result.metrics is not None, result.message
    frames = list(can.LogReader(str(base / "can" / "run.can.log")))
    for name in ("frames.asc", "frames.blf"):
        with can.Logger(str(base / "can" / name)) as writer:
            for frame in frames:
                writer.on_message_received(frame)
    return base


def _info_counts(log):
    status, out, err = omnitrack_here("log", "info", "--json", log)
    assert status == 0, err
    return {c["channel"]: c["count"] - c.get("malformed", 0) for c in json.loads(out)["channels"]}


def _mcap_counts(log, out):
    status, _, err = omnitrack_here("log", "export", log, "--format", "mcap", "-o", out)
    assert status == 0, err
    counts: dict[str, int] = {}
    with open(out, "rb") as f:
        reader = make_reader(f)
        for channel in reader.get_summary().channels.values():
            counts.setdefault(channel.topic, 0)
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] += 1
    # the poses drawn as paths are derived from the plant's and the firmware's messages
    return {t: n for t, n in counts.items() if not t.startswith("/pose/")}


@pytest.mark.parametrize("log", LOGS)
def test_mcap_carries_every_channel_info_lists(runs, tmp_path, log):
    info = _info_counts(runs / log)
    assert _mcap_counts(runs / log, tmp_path / "run.mcap") == info
    if log.startswith("can/") and not log.endswith(".lcmlog"):
        assert {f"can/1/{name}" for name in BENCH_FRAMES} <= set(info), sorted(info)
        assert len(info) >= 15, sorted(info)
