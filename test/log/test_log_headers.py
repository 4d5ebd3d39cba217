"""LCM event headers checked before lcm's reader sees the file: a length that does not fit, a
channel name too long or a lost sync word is a corrupt event at its byte offset (a warning and
exit 3 after what was read, or one error line if no event came before it), never a crash."""

import json
import random
import struct

import pytest

from log_support import ROOT, omnitrack, write_log
from omnitrack.errors import InputError
from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import headers
from omnitrack.logs.reader import LogEvents

HEADER = struct.Struct(">IqqII")  # sync, event number, timestamp, channel length, data length
SHOWN_EVENT = 40  # the event corrupted in the middle of the log


def offsets(data: bytes) -> list[int]:
    """Where every event of a sound log begins."""
    found, at = [], 0
    while at < len(data):
        found.append(at)
        _, _, _, channel, length = HEADER.unpack_from(data, at)
        at += HEADER.size + channel + length
    return found


def reference_walk(data: bytes) -> tuple[list[tuple[int, bytes, bytes]], int]:
    """The sound events, (offset, channel, data), one header at a time, and where they end."""
    at, events = 0, []
    while at < len(data):
        if at + HEADER.size > len(data):
            break
        sync, _, _, channel, length = HEADER.unpack_from(data, at)
        end = at + HEADER.size + channel + length
        if sync != headers.SYNC or not 1 <= channel <= 256 or end > len(data):
            break
        body = at + HEADER.size
        events.append((at, data[body : body + channel], data[body + channel : end]))
        at = end
    return events, at


@pytest.fixture(scope="module")
def bench_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    req = Request(
        scenario=load_scenario(ROOT / "hil" / "scenarios" / "circle.toml"),
        controller="robust",
        plant="changed",
        out_dir=out,
        duration_s=0.3,
        transport="sil",
        plot=False,
    )
    assert bench.run(req).metrics is not None
    return (out / "run.lcmlog").read_bytes()


def corrupt(data: bytes, at: int, field: str, value: int) -> bytes:
    """The log with one header field of the event at `at` replaced."""
    out = bytearray(data)
    where = {"sync": 0, "channel": 20, "data": 24}[field]
    out[at + where : at + where + 4] = value.to_bytes(4, "big")
    return bytes(out)


# name: the field of the event's header and its value, given the bytes left after the channel
CASES = {
    "data 2^31-1": ("data", lambda room: 2**31 - 1),
    "data 2^31": ("data", lambda room: 0x80000000),
    "data 2^32-1": ("data", lambda room: 0xFFFFFFFF),
    "data one past the end": ("data", lambda room: room + 1),
    "channel 257": ("channel", lambda room: 257),
    "bad sync word": ("sync", lambda room: 0xEDA1DA02),
}


def no_crash(proc):
    assert proc.returncode >= 0, f"killed by signal {-proc.returncode}"
    assert "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("command", ["info", "metrics"])
def test_a_bad_header_mid_log_is_a_corrupt_event_at_its_offset(bench_log, tmp_path, name, command):
    at = offsets(bench_log)[SHOWN_EVENT]
    field, value = CASES[name]
    room = len(bench_log) - (at + HEADER.size + HEADER.unpack_from(bench_log, at)[3])
    data = corrupt(bench_log, at, field, value(room))
    log = tmp_path / "bad.lcmlog"
    log.write_bytes(data)
    proc = omnitrack("log", command, "--json", log)
    no_crash(proc)
    assert proc.returncode == 3, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: "), proc.stderr
    assert f"truncated or corrupt event at byte {at} of {len(data)}" in lines[0]
    assert f"read {SHOWN_EVENT} complete events before it" in lines[0]
    result = json.loads(proc.stdout)
    if command == "info":
        assert result["truncated_at"] == at


@pytest.mark.parametrize("command", ["info", "metrics"])
def test_a_first_event_claiming_2_31_bytes_is_one_error_line_and_exit_3(
    bench_log, tmp_path, command
):
    log = tmp_path / "bad.lcmlog"
    log.write_bytes(corrupt(bench_log, 0, "data", 0x7FFFFFFF))
    proc = omnitrack("log", command, log)
    no_crash(proc)
    assert proc.returncode == 3
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "no complete event" in lines[0] and "at byte 0 of" in lines[0]
    assert "a data length of 2147483647, past the end of the file" in lines[0]


def test_the_walk_and_the_reader_agree_with_one_header_at_a_time(tmp_path, capfd):
    data = write_log(tmp_path / "run.lcmlog", steps=60).read_bytes()
    starts = offsets(data)
    rng = random.Random(5)
    path = tmp_path / "bad.lcmlog"
    sync = headers.SYNC.to_bytes(4, "big")
    for trial in range(300):
        bad = bytearray(data)
        for _ in range(rng.choice((1, 2))):
            at = rng.choice(starts)
            if rng.random() < 0.3:  # a sync word inside the channel or the data: not an event
                inside = at + HEADER.size + rng.randrange(40)
                bad[inside : inside + 4] = sync
            else:
                where = rng.choice((0, 20, 24))
                value = rng.choice(
                    (0, 1, 256, 257, 2**31 - 1, 2**31, 2**32 - 1, rng.randrange(400))
                )
                bad[at + where : at + where + 4] = value.to_bytes(4, "big")
        bad = bytes(bad[: rng.choice((len(bad), rng.randrange(1, len(bad))))])
        path.write_bytes(bad)
        expected, end = reference_walk(bad)
        walk = headers.walk(path)
        assert (walk.events, walk.end, walk.why is None) == (len(expected), end, end == len(bad))
        if not expected:
            continue
        assert walk.last == expected[-1][0], trial
        # lcm reads them all, and stops at a channel name that is not UTF-8
        readable = []
        for at, channel, body in expected:
            try:
                readable.append((channel.decode(), body))
            except UnicodeDecodeError:
                end = at
                break
        log = LogEvents(path)
        try:
            read = [(e.channel, e.data) for e in log]
        except InputError:
            read = []
        assert read == readable, trial
        assert log.truncated_at == (None if end == len(bad) or not read else end), trial
        assert capfd.readouterr().err == "", trial  # lcm said nothing of its own


def test_a_sound_log_walks_to_its_end(bench_log, tmp_path):
    log = tmp_path / "run.lcmlog"
    log.write_bytes(bench_log)
    walk = headers.walk(log)
    assert (walk.events, walk.end, walk.why) == (len(offsets(bench_log)), len(bench_log), None)
