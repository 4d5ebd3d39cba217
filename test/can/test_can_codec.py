"""The firmware's generated C codec against cantools' encoding, byte for byte, for every signal
of the DBC at its minimum, its maximum, one LSB and random values; the CRC against crccheck's
check value; and the bus load against the frame arithmetic of CAN 2.0."""

import random
import subprocess

import cantools
import pytest
from can_support import SOURCE_DBC, fault_record_frame

from omnitrack import builddir
from omnitrack.errors import InputError
from omnitrack.messages import busload, can_frames, protocol

PACK_TOOL = builddir.path("host", "bin", "omnitrack-can-pack")


def limits(sig):
    """The DBC's range of a signal (scale 1, offset 0: raw values), else the field's."""
    lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
    hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
    return int(max(lo, sig.minimum if sig.minimum is not None else lo)), int(
        min(hi, sig.maximum if sig.maximum is not None else hi)
    )


def signal_values(sig, rng):
    lo, hi = limits(sig)
    yield from (lo, hi, min(max(1, lo), hi), lo + 1, hi - 1)  # one LSB, where the range has it
    if sig.is_signed:
        yield -1
    for _ in range(20):
        yield rng.randint(lo, hi)


def cases():
    rng = random.Random(20261213)
    db = can_frames.database()
    for m in db.messages:
        for sig in m.signals:
            for v in signal_values(sig, rng):
                values = {}
                for other in m.signals:
                    values[other.name] = rng.randint(*limits(other))
                values[sig.name] = v
                yield m, values


@pytest.fixture(scope="module")
def pack_tool():
    if not PACK_TOOL.exists():
        pytest.fail(f"{PACK_TOOL} is not built; run `make`")
    return PACK_TOOL


def run_tool(tool, lines):
    out = subprocess.run(
        [str(tool)], input="\n".join(lines) + "\n", capture_output=True, text=True, check=True
    ).stdout
    return out.splitlines()


def test_generated_pack_equals_cantools(pack_tool):
    all_cases = list(cases())
    assert len(all_cases) > 1000
    lines = [
        f"pack {m.name} " + " ".join(str(vals[s.name]) for s in m.signals) for m, vals in all_cases
    ]
    packed = run_tool(pack_tool, lines)
    assert len(packed) == len(all_cases)
    for (m, vals), hexed in zip(all_cases, packed):
        expect = m.encode(vals, scaling=False, strict=True).hex()
        assert hexed == expect, (m.name, vals)


def test_generated_unpack_equals_cantools(pack_tool):
    rng = random.Random(7)
    db = can_frames.database()
    frames = [
        (m, bytes(rng.getrandbits(8) for _ in range(m.length)))
        for m in db.messages
        for _ in range(200)
    ]
    frames += [(m, bytes([0xFF] * m.length)) for m in db.messages] + [
        (m, bytes(m.length)) for m in db.messages
    ]
    out = run_tool(pack_tool, [f"unpack {m.name} {data.hex()}" for m, data in frames])
    for (m, data), line in zip(frames, out):
        decoded = m.decode(data, scaling=False, decode_choices=False)
        assert [int(v) for v in line.split()] == [decoded[s.name] for s in m.signals], m.name


def test_the_tool_refuses_an_unknown_message(pack_tool):
    res = subprocess.run([str(pack_tool)], input="pack NOPE 1\n", capture_output=True, text=True)
    assert res.returncode == 2 and res.stderr.startswith("error: ")


def test_crc8_is_sae_j1850():
    # The standard check value over "123456789"; the first two bytes play the identifier.
    assert can_frames.crc8(0x3231, b"3456789") == 0x4B


def test_dbc_is_one_source_for_the_build():
    # The build's copy, which the host reads, is the one generated from the committed files.
    assert can_frames.dbc_path().read_text() == SOURCE_DBC.read_text()
    db = cantools.database.load_file(str(SOURCE_DBC))
    assert all(m.frame_id <= can_frames.CMD_MASK for m in db.messages)  # room for the node id
    assert db.dbc.attributes["Baudrate"].value == 1_000_000


def test_worst_case_frame_lengths():
    # 47 framing bits + 8 per byte, plus one stuff bit per 4 of the 34 + 8n stuffed bits after
    # the first: 55 bits empty, 135 bits for 8 bytes (Davis et al., CAN schedulability).
    assert busload.worst_case_bits(0) == 55
    assert busload.worst_case_bits(8) == 135
    with pytest.raises(InputError):
        busload.worst_case_bits(9)


def test_default_bus_load_is_at_most_half_the_bus():
    load = busload.total_fraction(loop_hz=1000.0, telemetry_every=10, bitrate=1_000_000)
    # three 8-byte frames a period, four slow ones every tenth, a heartbeat at 10 Hz
    assert load == pytest.approx((3 * 135 * 1000 + 4 * 135 * 100 + 135 * 10) / 1e6)
    assert load <= 0.50
    assert busload.total_fraction(telemetry_every=1) > 0.50  # the full rate would not fit


def test_a_session_frame_is_checked_under_the_session_it_announces():
    enc = can_frames.Encoder(node=2, session=0xDEADBEEF)
    fid, data = enc.session_frame()
    assert fid == (2 << 5) | 15 and len(data) == 6
    assert data[-1] == can_frames.crc8(fid, data[:-1], 0xDEADBEEF)
    for run_session in (0, 0xDEADBEEF, 0x12345678, None):  # whatever the run's, it decodes
        name, node, sig = can_frames.decode(fid, data, run_session)
        assert (name, node, sig["session"]) == ("SESSION", 2, 0xDEADBEEF)
    forged = data[:-1] + bytes([can_frames.crc8(fid, data[:-1], 0x12345678)])
    assert can_frames.decode(fid, forged, 0x12345678) is None  # sealed under another session
    changed = bytes([data[0] ^ 1]) + data[1:]
    assert can_frames.decode(fid, changed, 0) is None
    # the bench's start is the announcement, then the configuration and ARM
    from omnitrack.messages import lcmtypes

    run = lcmtypes.load().run_control_t()
    run.command, run.robust, run.trajectory, run.scenario = protocol.CMD_RUN, 1, 2, "s"
    run.t0, run.start_time, run.u_limit, run.x0 = 150.0, 0.0, 1.0, [0.0, 0.0, 0.0]
    names = [can_frames.decode(f, d, 0xDEADBEEF)[0] for f, d in enc.run_control(run, 7)]
    assert names == ["SESSION", "CONFIG_A", "CONFIG_B", "CONFIG_C", "CONFIG_D", "ARM"]
    run.command = protocol.CMD_STOP
    assert [can_frames.decode(f, d, 0xDEADBEEF)[0] for f, d in enc.run_control(run, 7)] == ["STOP"]


def test_fault_records_and_triggers():
    fid, data = fault_record_frame(protocol.MCU_FAULT_BUSFAULT, 0x00008200, 1, 0x77)
    name, node, sig = can_frames.decode(fid, data, 0x77)
    assert (name, node) == ("FAULT_RECORD", 1)
    assert can_frames.fault_record(sig) == {
        "kind": "BusFault",
        "exception": 5,
        "cfsr": 0x8200,
        "forced": 1,
    }
    assert can_frames.decode(fid, data, 0x78) is None  # another run's
    for kind in (0, 2, 7, 255):  # not an exception a fault handler records
        fid, data = fault_record_frame(kind, 0, 0, 0)
        assert can_frames.fault_record(can_frames.decode(fid, data, 0)[2]) is None
    enc = can_frames.Encoder(node=1, session=9)
    for kind, name in can_frames.fault_kinds().items():
        fid, data = enc.fault_trigger(kind)
        assert can_frames.decode(fid, data, 9)[2]["kind"] == kind, name
    for bad in (0, 2, 7, -1, "3"):
        with pytest.raises(InputError):
            enc.fault_trigger(bad)
