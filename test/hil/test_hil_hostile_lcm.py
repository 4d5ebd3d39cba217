"""Hostile LCM messages on a running bench's bus, over --link lcm and sil: the 84-byte PATH whose
segment count wraps lcm-gen's bounds check (2^31-1; also 2^30, -1 and one past the firmware's
bound), RUN and BENCH whose lengths wrap, truncated ACTUATORS, TELEMETRY and SENSORS, all under
the run's own session. The plant and the firmware decode none of them: both survive, the run
completes ok with every step, and each process counts what it refused before decoding."""

import re
import struct
import time

import lcm
import pytest
from bus_attack import run_under_attack

from hil_support import ROOT
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import verdict
from omnitrack.messages import lcmtypes, protocol

SCENARIO = ROOT / "hil" / "scenarios" / "rose-feasible.toml"
SESSION = 0x1517_2021_0000_2100
COUNTS = (2**31 - 1, 2**30, -1, protocol.PATH_MAX_SEGMENTS + 1)


def with_count(encoded: bytes, at: int, n: int) -> bytes:
    """The message with the int32 at `at` (a length field) set to n."""
    return encoded[:at] + struct.pack(">i", n) + encoded[at + 4 :]


def hostile(types):
    """(channel suffix, bytes): every one malformed, none of another session."""
    out = []
    head = types.path_t._get_packed_fingerprint() + struct.pack(">qq", 0, SESSION)
    out += [("PATH", head + struct.pack(">i", n) + bytes(56)) for n in COUNTS]  # 84 bytes each
    n = protocol.PATH_MAX_SEGMENTS + 1  # one past the bound, its segments all there
    out.append(
        ("PATH", head + struct.pack(">i", n) + bytes(n * 4 * (1 + 3 * protocol.PATH_COEFFS)))
    )
    run = types.run_control_t()
    run.session, run.command, run.scenario = SESSION, protocol.CMD_STOP, "stop"
    at = 8 + 8 + 8 + 1  # fingerprint, utime, session, command: the scenario's length
    out += [("RUN", with_count(run.encode(), at, n)) for n in (2**31 - 1, -1, 0)]
    info = types.bench_info_t()
    info.session, info.path_segments = SESSION, 0
    enc = info.encode()  # path_segments is its last field: the arrays after it are empty
    out += [("BENCH", with_count(enc, len(enc) - 4, n) + bytes(64)) for n in COUNTS]
    for name, ch in (
        ("actuators_t", "ACTUATORS"),
        ("telemetry_t", "TELEMETRY"),
        ("sensors_t", "SENSORS"),
    ):
        m = getattr(types, name)()
        m.session = SESSION
        out.append((ch, m.encode()[:-1]))  # one byte short
    return out


def attack(url, prefix, done):
    types = lcmtypes.load()
    lc = lcm.LCM(url)
    messages = hostile(types)
    # Again and again while the run steps: the processes may not listen yet when it is found.
    while not done.is_set():
        for ch, data in messages:
            lc.publish(prefix + ch, data)
        time.sleep(0.05)


def refused(err_path, who):
    text = err_path.read_text()
    m = re.search(rf"^{who}: (\d+) messages refused before decoding", text, re.M)
    return int(m.group(1)) if m else 0


@pytest.mark.parametrize("transport", ["lcm", "sil"])
def test_hostile_lengths_neither_crash_nor_steer_and_are_counted(tmp_path, target, transport):
    if target != "posix":
        pytest.skip("the C decoders under test are the posix firmware's")
    sc = load_scenario(SCENARIO)
    req = Request(
        scenario=sc,
        controller="robust",
        plant="changed",
        out_dir=tmp_path / transport,
        duration_s=1.5,
        plot=False,
        transport=transport,
        session=SESSION,
        pace=1,  # the run lasts while the messages come
    )
    result = run_under_attack(req, attack)
    # Both survived and nothing was acted on: a forged stop or path would have ended or
    # changed the run, a message decoded under another session would count as foreign. None of
    # it reached the score: the run is ok, and its line names what was refused.
    m = result.metrics
    assert result.ok and m["ok"], result.message
    strangers = verdict.strangers(m)
    assert strangers.startswith("refused on the run's channels: 0 of another session, ")
    assert strangers.endswith(" malformed (docs/security.md)")
    assert m["missing_steps"] == 0 and m["disarmed_steps"] == 0
    assert m["steps"] == m["expected_steps"] == sc.steps(1.5)
    assert not m["failsafe"]["tripped"] and not m["diverged"]
    assert m["link"]["foreign_messages"] == m["link"]["conflicting_messages"] == 0
    assert result.timing["plant_saw"]["foreign"] == 0
    to_plant = sum(ch != "SENSORS" for ch, _ in hostile(lcmtypes.load()))
    plant_refused = refused(result.out_dir / "plant.stderr.txt", "plant")
    assert plant_refused >= to_plant
    assert result.timing["plant_saw"]["malformed"] == plant_refused
    # the log holds them too (the plant logs every message on the run's channels)
    assert m["link"]["malformed_messages"] > 0
    if transport == "sil":
        # the firmware in the plant's process sees the bench's RUN and PATH
        assert refused(result.out_dir / "plant.stderr.txt", "sil") >= len(COUNTS) + 1 + 3
    else:
        # the firmware process: PATH, RUN and SENSORS
        assert refused(result.out_dir / "firmware.stderr.txt", "lcm") >= len(COUNTS) + 1 + 3 + 1
