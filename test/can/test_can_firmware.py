"""The firmware's CAN build met as a user meets it on the bus: configured, armed and stepped by
python-can over SLCAN; every kind of bad input refused, counted in HEARTBEAT and never acted on;
and the same commands as the LCM build for the same samples."""

import socket
import subprocess
import time

import pytest
from can_support import NODE, SlcanDevice, receive_until, send

from omnitrack.errors import InputError
from omnitrack.messages import can_frames, protocol


@pytest.fixture
def device():
    d = SlcanDevice()
    yield d
    d.stop()


def heartbeat(bus):
    _, hb = receive_until(bus, "HEARTBEAT", timeout_s=1.0)
    assert hb is not None, "no heartbeat within 1 s"
    return hb[2]


def configure(enc, bus, trajectory=2, tag=7):
    send(
        bus,
        enc.configuration(
            robust=True,
            trajectory=trajectory,
            t0_s=150.0,
            start_s=0.0,
            u_limit=1.0,
            x0=(0.0, 0.0, 0.0),
            tag=tag,
            where="test",
        ),
    )


def step(enc, bus, k, counts=(0, 0, 0)):
    send(
        bus,
        [
            enc.frame(
                "SENSORS",
                encoder0=counts[0] & 0xFFFF,
                encoder1=counts[1] & 0xFFFF,
                encoder2=counts[2] & 0xFFFF,
                step=k & 0xFF,
            )
        ],
    )
    _, bridges = receive_until(bus, "BRIDGES", timeout_s=1.0)
    return bridges


def test_a_configured_run_is_answered_and_stopped(device):
    bus = device.bus()
    enc = can_frames.Encoder(node=NODE)
    assert step(enc, bus, 0) is None  # nothing before a configuration
    configure(enc, bus)
    for k in range(5):
        b = step(enc, bus, k, (7 * k, -5 * k, 3 * k))
        assert b is not None and b[2]["step"] == k
    assert heartbeat(bus)["refused"] == 0
    send(bus, [enc.stop()])
    bus.shutdown()
    code, err = device.stop()
    assert code == 0, err
    assert "0 frames (length 0, identifier 0, crc 0, counter 0, range 0)" in err


def test_bad_frames_are_counted_and_never_acted_on(device):
    bus = device.bus()
    enc = can_frames.Encoder(node=NODE)
    fid, good = enc.frame("CONFIG_A", trajectory=2, robust=1, time_scaling=0, u_limit=1 << 20)
    bad = [
        (fid, good[:-1]),  # wrong length
        ((NODE << 5) | 0x1F, bytes(8)),  # our node, unknown identifier
        (fid, good[:-1] + bytes([good[-1] ^ 0xFF])),  # bad CRC
    ]
    send(bus, bad)
    send(bus, [(fid, good), (fid, good)])  # the repeat has a stale counter
    # a forged configuration with a bad CRC does not configure: a sample gets no answer
    frames = enc.configuration(
        robust=True,
        trajectory=2,
        t0_s=150.0,
        start_s=0.0,
        u_limit=1.0,
        x0=(0, 0, 0),
        tag=9,
        where="test",
    )
    arm_id, arm = frames[-1]
    send(bus, frames[:-1] + [(arm_id, arm[:-1] + bytes([arm[-1] ^ 1]))])
    assert step(enc, bus, 0) is None
    hb = heartbeat(bus)
    assert hb["refused"] == 5
    # and the firmware still works for good frames; the first step's status flags the refusals
    configure(enc, bus, tag=10)
    assert step(enc, bus, 0) is not None
    _, tel = receive_until(bus, "TEL_STEP", timeout_s=1.0)
    assert tel[2]["status"] & protocol.STATUS_LINK_REFUSED
    assert not tel[2]["status"] & protocol.STATUS_DISARMED
    step(enc, bus, 1)
    _, tel = receive_until(bus, "TEL_STEP", timeout_s=1.0)
    assert not tel[2]["status"] & protocol.STATUS_LINK_REFUSED
    send(bus, [enc.stop()])
    bus.shutdown()
    code, err = device.stop()
    assert code == 0
    assert (
        "refused: 0 SLCAN lines, 5 frames (length 1, identifier 1, crc 2, counter 1, range 0)"
        in err
    )


def test_a_broken_path_upload_is_refused_whole(device):
    from omnitrack.messages import lcmtypes

    bus = device.bus()
    enc = can_frames.Encoder(node=NODE)
    types = lcmtypes.load()
    path = types.path_t()
    path.n_segments, path.duration_us = 1, [1_000_000]
    path.x_q20 = [[0, 2 << 20, 0, 0, 0, 0]]
    path.y_q20 = [[0] * 6]
    path.th_q20 = [[0] * 6]
    frames = enc.path(path)
    send(bus, frames[:5] + frames[6:])  # a missing chunk
    configure(enc, bus, trajectory=3)
    b = step(enc, bus, 0)
    assert b is not None and (b[2]["compare0"], b[2]["compare1"], b[2]["compare2"]) == (0, 0, 0)
    assert (b[2]["direction0"], b[2]["direction1"], b[2]["direction2"]) == (0, 0, 0)
    frames = enc.path(path)
    fid, data = frames[0]
    frames[0] = enc.frame("PATH_BEGIN", n_segments=1, path_crc=1)  # a bad path CRC
    send(bus, frames)
    configure(enc, bus, trajectory=3, tag=8)
    _, tel = receive_until(bus, "TEL_STEP", timeout_s=0.2)
    b = step(enc, bus, 0)
    assert b is not None
    _, tel = receive_until(bus, "TEL_STEP", timeout_s=1.0)
    assert tel[2]["status"] & 0x8000  # disarmed: no path
    send(bus, enc.path(path))  # the whole path takes effect
    configure(enc, bus, trajectory=3, tag=11)
    step(enc, bus, 0)
    _, tel = receive_until(bus, "TEL_STEP", timeout_s=1.0)
    assert not tel[2]["status"] & 0x8000
    bus.shutdown()


def test_malformed_slcan_lines_a_long_line_and_a_flood(device):
    raw = socket.create_connection(("127.0.0.1", device.port))
    lines = [
        b"t12\r",
        b"tZZZ0\r",
        b"t0229" + b"00" * 9 + b"\r",
        b"T0000002200\r",
        b"r0220\r",
        b"Q\r",
    ]
    raw.sendall(b"".join(lines))
    raw.sendall(b"A" * 100_000 + b"\r")
    # 10^5 frames in one burst, each with a bad CRC
    flood = b"t0228" + b"00" * 8 + b"\r"
    raw.sendall(flood * 100_000)
    # Every node hears every frame: join once the flood has gone by, not to read 10^5 of them.
    time.sleep(1.0)
    bus = device.bus()
    enc = can_frames.Encoder(node=NODE)
    configure(enc, bus)
    assert step(enc, bus, 0) is not None  # still serving
    send(bus, [enc.stop()])
    bus.shutdown()
    raw.close()
    code, err = device.stop()
    assert code == 0
    assert "refused: 7 SLCAN lines, 100000 frames" in err, err


def test_same_commands_as_the_lcm_build(device):
    """The same configuration and samples to both builds: the same bridge commands."""
    import lcm

    from omnitrack.hil.lcm_transport import free_udp_port, lcm_url
    from omnitrack.hil.target import posix_firmware
    from omnitrack.messages import lcmtypes

    types = lcmtypes.load()
    url, prefix = lcm_url(free_udp_port()), "CMP_"
    fw = subprocess.Popen(  # paced by hand: no link watchdog
        [str(posix_firmware()), "--lcm-url", url, "--prefix", prefix, "--link-timeout-ms", "0"]
    )
    lc = lcm.LCM(url)
    replies: dict = {}  # by seq: a repeated first sample is answered again, identically
    lc.subscribe(
        prefix + "ACTUATORS",
        lambda ch, data: replies.setdefault(
            types.actuators_t.decode(data).seq, types.actuators_t.decode(data)
        ),
    )
    run = types.run_control_t()
    run.command, run.scenario, run.robust, run.trajectory = 1, "cmp", 1, 0
    run.t0, run.start_time, run.u_limit, run.x0, run.steps = 150.0, 0.0, 1.0, [5.0, -1.0, 0.0], 50
    bus = device.bus()
    enc = can_frames.Encoder(node=NODE)
    send(
        bus,
        enc.configuration(
            robust=True,
            trajectory=0,
            t0_s=150.0,
            start_s=0.0,
            u_limit=1.0,
            x0=(5.0, -1.0, 0.0),
            tag=3,
            where="test",
        ),
    )
    over_can = []
    for k in range(50):
        counts = [(k * k * 3) & 0xFFFFFFFF, (-k * 11) & 0xFFFFFFFF, (k * 5) & 0xFFFFFFFF]
        s = types.sensors_t()
        s.utime, s.seq, s.encoder = (
            k * 1000,
            k,
            [c - (1 << 32) if c >= 1 << 31 else c for c in counts],
        )
        # Until the firmware's LCM is up nothing answers: repeat the start and the first
        # sample, as the plant does (a repeated start is filtered, a repeated sample replayed).
        deadline = time.monotonic() + (5.0 if k == 0 else 1.0)
        while len(replies) <= k and time.monotonic() < deadline:
            if k == 0:
                lc.publish(prefix + "RUN", run.encode())
            lc.publish(prefix + "SENSORS", s.encode())
            lc.handle_timeout(100)
        over_can.append(step(enc, bus, k, counts))
    run.command = 2
    lc.publish(prefix + "RUN", run.encode())
    fw.wait(timeout=5)
    bus.shutdown()
    assert sorted(replies) == list(range(50))
    for a, b in zip((replies[k] for k in range(50)), over_can):
        assert list(a.pwm_compare) == [b[2]["compare0"], b[2]["compare1"], b[2]["compare2"]], a.seq
        assert list(a.direction) == [b[2]["direction0"], b[2]["direction1"], b[2]["direction2"]], (
            a.seq
        )


def _run_start(session: int, tag: int = 21):
    """A run_control_t start, as the bench publishes it (the Encoder turns it into frames)."""
    from omnitrack.messages import lcmtypes

    run = lcmtypes.load().run_control_t()
    run.command, run.scenario, run.robust, run.trajectory = protocol.CMD_RUN, "s", 1, 2
    run.t0, run.start_time, run.u_limit, run.x0, run.steps = 150.0, 0.0, 1.0, [0.0, 0.0, 0.0], tag
    run.session = session
    return run


def test_a_session_frame_from_python_opens_the_run_on_an_unpinned_firmware(device):
    """The Python Encoder's SESSION, decoded by the C codec: a board without a session in advance
    (as an MCU image) checks the run's frames, and seals its own, under the announced session."""
    session = 0x1234_5678_9ABC_DEF1  # the bench's 63 bits; the frames carry the low 32
    bus = device.bus()
    enc = can_frames.Encoder(node=NODE, session=session & 0xFFFFFFFF)
    # without the announcement, the run's configuration fails its CRCs: refused, not acted on
    send(bus, enc.run_control(_run_start(session), tag=3)[1:])
    assert step(enc, bus, 0) is None
    assert heartbeat(bus)["refused"] == 6  # CONFIG_A..D, ARM and the sample
    # SESSION first, as the bench and the gateway send it before every configuration
    frames = enc.run_control(_run_start(session), tag=4)
    assert can_frames.decode(*frames[0], session=0)[0] == "SESSION"  # checked under its own
    assert can_frames.decode(*frames[0], session=None)[2]["session"] == session & 0xFFFFFFFF
    send(bus, frames)
    send(bus, [enc.frame("SENSORS", encoder0=0, encoder1=0, encoder2=0, step=0)])
    _, b = receive_until(bus, "BRIDGES", timeout_s=1.0, session=session & 0xFFFFFFFF)
    assert b is not None and b[2]["step"] == 0
    # the board's frames are sealed under the run's session now: under none they fail
    send(bus, [enc.frame("SENSORS", encoder0=3, encoder1=0, encoder2=0, step=1)])
    _, b = receive_until(bus, "BRIDGES", timeout_s=0.5)
    assert b is None
    _, hb = receive_until(bus, "HEARTBEAT", timeout_s=1.0, session=session & 0xFFFFFFFF)
    assert hb[2]["state"] == 2 and hb[2]["refused"] == 6
    # live now: another session's announcement is refused and reported as foreign
    other = can_frames.Encoder(node=NODE, session=0x0BAD_F00D)
    other.counters = dict(enc.counters)  # a fresh alive counter: not refused as a repeat
    send(bus, [other.session_frame()])
    send(bus, [enc.frame("SENSORS", encoder0=6, encoder1=0, encoder2=0, step=2)])
    _, tel = receive_until(bus, "TEL_STEP", timeout_s=1.0, session=session & 0xFFFFFFFF)
    assert tel is not None and tel[2]["status"] & protocol.STATUS_FOREIGN
    send(bus, [enc.stop()])
    bus.shutdown()
    code, err = device.stop()
    assert code == 0, err
    assert "firmware: 1 foreign messages refused" in err


def test_a_pinned_firmware_counts_another_sessions_frame_as_foreign():
    session = 0x7EED_0000_4242_1717
    d = SlcanDevice(session=session)
    try:
        bus = d.bus()
        low = session & 0xFFFFFFFF
        enc = can_frames.Encoder(node=NODE, session=low)
        other = can_frames.Encoder(node=NODE, session=0x5151)
        other.counters = {"SESSION": 8}  # ahead of the run's, so neither is a stale repeat
        send(bus, [other.session_frame()])  # disarmed, but the session is pinned
        send(bus, other.run_control(_run_start(0x5151), tag=5)[1:])  # its configuration: CRCs fail
        send(bus, enc.run_control(_run_start(session), tag=6))  # the run's own, announced again
        send(bus, [enc.frame("SENSORS", encoder0=0, encoder1=0, encoder2=0, step=0)])
        _, b = receive_until(bus, "BRIDGES", timeout_s=1.0, session=low)
        assert b is not None
        _, tel = receive_until(bus, "TEL_STEP", timeout_s=1.0, session=low)
        assert tel[2]["status"] & protocol.STATUS_FOREIGN  # the other session's announcement
        send(bus, [enc.stop()])
        bus.shutdown()
    finally:
        code, err = d.stop()
    assert code == 0, err
    assert "firmware: 1 foreign messages refused" in err
    assert "crc 5," in err  # the other session's configuration


def test_a_fault_trigger_is_refused_and_counted_by_a_board_that_does_not_fault(device):
    bus = device.bus()
    enc = can_frames.Encoder(node=NODE)
    send(bus, [enc.fault_trigger(protocol.MCU_FAULT_HARDFAULT)])
    # a kind outside 3..6, packed by hand (the Encoder refuses to): refused as out of range
    fid, good = enc.fault_trigger(protocol.MCU_FAULT_USAGEFAULT)
    bad = bytes([7, good[1]])
    send(bus, [(fid, bad + bytes([can_frames.crc8(fid, bad)]))])
    hb = heartbeat(bus)
    assert hb["refused"] == 2
    with pytest.raises(InputError):
        enc.fault_trigger(7)
    configure(enc, bus)
    assert step(enc, bus, 0) is not None  # still serving
    send(bus, [enc.stop()])
    bus.shutdown()
    code, err = device.stop()
    assert code == 0, err
    assert "range 1), 1 fault triggers refused by the board" in err
