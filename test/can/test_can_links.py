"""The other ways onto the bus: SocketCAN where a vcan interface can be made, the gateway that
shows a CAN controller on LCM, a scenario that names its link, and CAN logs in ASC and BLF."""

import json
import math
import subprocess
import sys
import time

import can
import lcm
import pytest
from can_support import NODE, ROOT, SlcanDevice

from omnitrack.hil import bench
from omnitrack.hil.lcm_transport import free_udp_port, lcm_url, wait_listening
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.messages import can_frames, lcmtypes


def _vcan() -> str | None:
    """vcan0 if it exists or can be made here, else None."""
    if subprocess.run(["ip", "link", "show", "vcan0"], capture_output=True).returncode == 0:
        return "vcan0"
    made = subprocess.run(
        ["ip", "link", "add", "dev", "vcan0", "type", "vcan"], capture_output=True
    )
    if made.returncode != 0:
        return None
    subprocess.run(["ip", "link", "set", "up", "vcan0"], capture_output=True)
    return "vcan0"


def test_socketcan_run_matches_lcm(tmp_path):
    iface = _vcan()
    if iface is None:
        pytest.skip(
            "no SocketCAN here: `ip link add dev vcan0 type vcan` failed (no vcan module); "
            "the SLCAN tests cover the CAN link"
        )
    sc = load_scenario(ROOT / "hil" / "scenarios" / "circle.toml")
    runs = {}
    for link, options in (("lcm", {}), ("can", {"interface": "socketcan", "channel": iface})):
        req = Request(
            scenario=sc,
            controller="robust",
            plant="changed",
            out_dir=tmp_path / link,
            duration_s=5.0,
            transport=link,
            transport_options=options,
            plot=False,
        )
        runs[link] = bench.run(req)
        assert runs[link].ok, runs[link].message
    for key in ("steps", "energy_electrical_J", "disarmed_steps"):
        assert runs["lcm"].metrics[key] == runs["can"].metrics[key]


def test_the_gateway_shows_a_can_controller_on_lcm():
    """An LCM bench drives the CAN firmware through `omnitrack can bridge`: RUN and SENSORS
    in, ACTUATORS out, with the commands the LCM firmware gives for the same samples."""
    device = SlcanDevice()
    url, prefix = lcm_url(free_udp_port()), "GW_"
    bridge = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "omnitrack",
            "can",
            "bridge",
            "--can-interface",
            "slcan",
            "--can-channel",
            device.url,
            "--lcm-url",
            url,
            "--prefix",
            prefix,
            "--duration",
            "8",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    types = lcmtypes.load()
    lc = lcm.LCM(url)
    got = []
    lc.subscribe(prefix + "ACTUATORS", lambda ch, data: got.append(types.actuators_t.decode(data)))
    tel = []
    lc.subscribe(prefix + "TELEMETRY", lambda ch, data: tel.append(types.telemetry_t.decode(data)))
    # the gateway listens once its LCM socket is bound, and past LCM's start-up self-test
    assert wait_listening(bridge, int(url.split(":")[2].split("?")[0]), 30.0), (
        "the gateway never listened"
    )
    time.sleep(0.5)
    run = types.run_control_t()
    run.command, run.scenario, run.robust, run.trajectory = 1, "gw", 1, 2
    run.t0, run.start_time, run.u_limit, run.x0, run.steps = 150.0, 0.0, 1.0, [0.0, 0.0, 0.0], 20
    lc.publish(prefix + "RUN", run.encode())
    time.sleep(0.2)
    for k in range(20):
        s = types.sensors_t()
        s.utime, s.seq, s.encoder = k * 1000, k, [7 * k, -5 * k, 3 * k]
        lc.publish(prefix + "SENSORS", s.encode())
        deadline = time.monotonic() + 1.0
        while len(got) <= k and time.monotonic() < deadline:
            lc.handle_timeout(20)
    deadline = time.monotonic() + 1.0
    while len(tel) < 20 and time.monotonic() < deadline:  # the last step's telemetry
        lc.handle_timeout(20)
    run.command = 2
    lc.publish(prefix + "RUN", run.encode())
    out, err = bridge.communicate(timeout=20)
    code, _ = device.stop()
    assert bridge.returncode == 0, err
    assert [a.seq for a in got] == list(range(20))
    assert "messages to LCM" in out
    assert all(a.status & 0x8000 == 0 for a in got)
    assert any(any(c > 0 for c in a.pwm_compare) for a in got)
    # the path clock's lag (TEL_CLOCK) on the slow telemetry's steps, 0 without time scaling
    lags = {t.seq: t.time_lag for t in tel}
    assert sorted(lags) == list(range(20))
    assert [k for k, v in lags.items() if math.isfinite(v)] == [0, 10] and lags[10] == 0.0


def test_a_scenario_names_its_link(tmp_path):
    text = (ROOT / "hil" / "scenarios" / "circle.toml").read_text()
    assert "\nlink" not in text
    scenario = tmp_path / "circle-can.toml"
    scenario.write_text(text.replace("[scenario]\n", '[scenario]\nlink = "can"\n', 1))
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "omnitrack",
            "hil",
            "run",
            scenario,
            "--duration",
            "2",
            "--out",
            tmp_path / "out",
            "--quiet",
            "--bench",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "out" / "run.can.log").exists()
    timing = json.loads((tmp_path / "out" / "timing.json").read_text())
    # the bench heard the firmware on the bus (its reader drains what it can: a 2 s run lasts a
    # fraction of a second, so it may hear none of the 20 heartbeats)
    assert timing["can"]["refused"] == 0 and timing["can"]["frames"] >= 1
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[scenario]\n", '[scenario]\nlink = "ethercat"\n', 1))
    res = subprocess.run(
        [sys.executable, "-m", "omnitrack", "hil", "run", bad, "--out", tmp_path / "x"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "scenario.link" in res.stderr


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_log_tools_read_asc_and_blf(tmp_path, suffix):
    # Frames of a real run, written by python-can's own writers, read back by the log tools.
    device = SlcanDevice()
    from can_support import send

    from omnitrack.messages import can_frames

    bus = device.bus()
    enc = can_frames.Encoder(node=NODE)
    send(
        bus,
        enc.configuration(
            robust=True,
            trajectory=2,
            t0_s=150.0,
            start_s=0.0,
            u_limit=1.0,
            x0=(0, 0, 0),
            tag=1,
            where="test",
        ),
    )
    path = tmp_path / f"frames{suffix}"
    writer = can.Logger(str(path))
    for k in range(10):
        send(bus, [enc.frame("SENSORS", encoder0=k, encoder1=0, encoder2=0, step=k)])
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            msg = bus.recv(0.1)
            if msg is None:
                break
            writer.on_message_received(msg)
            if msg.arbitration_id == (NODE << 5) | 4:
                break
    writer.stop()
    bus.shutdown()
    device.stop()
    res = subprocess.run(
        [sys.executable, "-m", "omnitrack", "log", "info", path, "--json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    counts = {c["channel"]: c["count"] for c in json.loads(res.stdout)["channels"]}
    assert counts["can/1/BRIDGES"] == 10 and counts["can/1/TEL_STEP"] == 10
    res = subprocess.run(
        [sys.executable, "-m", "omnitrack", "log", "export", path, "-o", tmp_path / "t"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "t" / "can_1_BRIDGES.csv").read_text().count("\n") == 11


def test_bad_can_logs_are_one_line_errors(tmp_path):
    cases = {"empty.log": b"", "garbage.log": b"(12.5) can0 ZZZ#GG\n", "binary.blf": b"\x00" * 64}
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        res = subprocess.run(
            [sys.executable, "-m", "omnitrack", "log", "info", p],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        assert res.returncode == 2, (name, res.stdout, res.stderr)
        assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1, (name, res.stderr)


def test_a_fault_record_reaches_the_bench_and_the_gateways_lcm():
    """A controller that reset after a fault reports FAULT_RECORD: the bench's reader keeps it,
    the gateway publishes it as controller_fault_t; another run's, another node's or one naming
    no exception a handler records is refused."""
    from can_support import fault_record_frame

    from omnitrack.hil.can_bridge import CanBridge
    from omnitrack.hil.can_transport import CanTransport
    from omnitrack.messages import protocol

    good = fault_record_frame(protocol.MCU_FAULT_HARDFAULT, 0x00020000, 1, 0x55)
    bad = [
        fault_record_frame(protocol.MCU_FAULT_HARDFAULT, 1, 0, 0x56),  # another session
        fault_record_frame(9, 1, 0, 0x55),  # no such exception
    ]
    other_node = fault_record_frame(protocol.MCU_FAULT_BUSFAULT, 1, 0, 0x55, node=NODE + 1)

    class Bus:  # what python-can's bus hands the reader, then closed under it
        def __init__(self, frames):
            self.frames = [can.Message(arbitration_id=f, data=d) for f, d in frames]

        def recv(self, timeout):
            if not self.frames:
                raise can.CanError("closed")
            return self.frames.pop(0)

    link = CanTransport(node=NODE)
    link.set_session(0x1_0000_0055)  # the frames carry the low 32 bits
    link._bus = Bus([*bad, other_node, good])
    link._read()
    assert link.seen["fault_record"] == {
        "kind": "HardFault",
        "exception": 3,
        "cfsr": 0x20000,
        "forced": 1,
        "bridges_off": None,  # no bridge command was heard before it
    }
    # A record after a command with every bridge off says so; after a driven one, it says not.
    enc = can_frames.Encoder(node=NODE)
    enc.session = 0x55
    for compare, off in ((0, True), (100, False)):
        bridges = enc.frame(
            "BRIDGES",
            compare0=compare,
            direction0=0,
            compare1=0,
            direction1=0,
            compare2=0,
            direction2=0,
            step=0,
        )
        link._bus = Bus([bridges, good])
        link._read()
        assert link.seen["fault_record"]["bridges_off"] is off
    assert link.seen["bad_frames"] == 2

    types = lcmtypes.load()
    url = lcm_url(free_udp_port())
    bridge = CanBridge(None, url, "FR_", node=NODE)
    bridge.session = 0x55
    lc = lcm.LCM(url)
    got = []
    lc.subscribe(
        "FR_CONTROLLER_FAULT", lambda ch, d: got.append(types.controller_fault_t.decode(d))
    )
    for fid, data in [*bad, other_node]:
        bridge._from_can(fid, data)
    assert bridge.counts["fault_records"] == 0 and bridge.counts["bad_frames"] == 2
    bridge._from_can(*good)
    deadline = time.monotonic() + 2.0
    while not got and time.monotonic() < deadline:
        lc.handle_timeout(50)
    assert len(got) == 1 and bridge.counts["fault_records"] == 1
    f = got[0]
    assert (f.kind, f.exception, f.cfsr, f.forced) == ("HardFault", 3, 0x20000, 1)
    assert (f.session, f.seq) == (0x55, -1)
