"""The DBC of one node (`omnitrack can dbc`, and run.can.dbc beside every CAN run's run.can.log):
a tool that decodes with a DBC alone decodes every frame of a run."""

import random
import subprocess
import sys

import can
import cantools
import pytest
from can_support import ROOT, SOURCE_DBC

from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.messages import can_frames


def omnitrack(*args):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


@pytest.fixture(scope="module")
def can_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("can")
    req = Request(
        scenario=load_scenario(ROOT / "hil" / "scenarios" / "circle.toml"),
        controller="robust",
        plant="changed",
        out_dir=out,
        duration_s=0.3,
        transport="can",
        plot=False,
    )
    result = bench.run(req)
    assert result.metrics is not None, result.message
    return out


def test_every_frame_of_a_run_decodes_with_the_dbc_beside_it(can_run):
    db = cantools.database.load_file(str(can_run / "run.can.dbc"))
    frames = list(can.LogReader(str(can_run / "run.can.log")))
    assert len(frames) > 300  # a frame each way per step, and the configuration
    for frame in frames:
        decoded = db.decode_message(frame.arbitration_id, bytes(frame.data), scaling=False)
        # the bench's own decoder (node 0's database, the node taken off the id) agrees
        name, node, signals = can_frames.decode(frame.arbitration_id, bytes(frame.data), None)
        assert (node, name) == (1, db.get_message_by_frame_id(frame.arbitration_id).name)
        assert decoded == signals
    # and cantools' command line, which prints a line for each frame it does not know
    proc = subprocess.run(
        [str(ROOT / ".venv" / "bin" / "cantools"), "decode", str(can_run / "run.can.dbc")],
        stdin=(can_run / "run.can.log").open("rb"),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count(" ::\n") == len(frames)
    assert "Unknown" not in proc.stdout


def _signals(message):
    return [
        (s.name, s.start, s.length, s.byte_order, s.is_signed, s.scale, s.offset, s.minimum)
        + (s.maximum, s.unit, s.receivers)
        for s in message.signals
    ]


def test_node_0_is_the_source_dbc(tmp_path):
    out = tmp_path / "node0.dbc"
    proc = omnitrack("can", "dbc", "--node", "0", "-o", out)
    assert proc.returncode == 0, proc.stderr
    made, source = (cantools.database.load_file(str(p)) for p in (out, SOURCE_DBC))
    assert sorted(m.frame_id for m in made.messages) == sorted(m.frame_id for m in source.messages)
    rng = random.Random(0)
    for want in source.messages:
        got = made.get_message_by_frame_id(want.frame_id)
        assert (got.name, got.length, got.senders, got.cycle_time, got.comment) == (
            want.name,
            want.length,
            want.senders,
            want.cycle_time,
            want.comment,
        )
        assert _signals(got) == _signals(want)
        for _ in range(50):
            payload = rng.randbytes(want.length)
            assert got.decode(payload, scaling=False) == want.decode(payload, scaling=False)


def test_node_n_shifts_every_identifier(tmp_path):
    out = tmp_path / "node63.dbc"
    assert omnitrack("can", "dbc", "--node", "63", "-o", out).returncode == 0
    made, source = (cantools.database.load_file(str(p)) for p in (out, SOURCE_DBC))
    assert {m.name: m.frame_id for m in made.messages} == {
        m.name: (63 << 5) | m.frame_id for m in source.messages
    }
    assert "(node 63 here;" in made.buses[0].comment


@pytest.mark.parametrize("node", ["64", "-1", "x", "1.5", ""])
def test_a_bad_node_is_one_error_line(tmp_path, node):
    out = tmp_path / "bad.dbc"
    proc = omnitrack("can", "dbc", "--node", node, "-o", out)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --node: a CAN node id is 0..63")
    assert not out.exists() and list(tmp_path.iterdir()) == []
