"""`omnitrack can bridge` against hostile peers: an SLCAN device that sends malformed lines (bad
hex, a line cut short, bytes that are not text) and LCM messages with a right fingerprint and a
wrong body, or values no frame can carry. Each is counted as refused and skipped; the bridge goes
on with both sides."""

import socket
import threading
import time

import can
import lcm
from can_support import NODE, fault_record_frame

from omnitrack.hil.can_bridge import CanBridge
from omnitrack.hil.lcm_transport import free_udp_port, lcm_url
from omnitrack.messages import can_frames, lcmtypes, protocol

MALFORMED = (b"tZZZ800\r", b"t12\r", b"t0218GG00000000000000\r")
NOT_TEXT = b"\xff\xfe\r"


def _slcan(fid: int, data: bytes) -> bytes:
    return f"t{fid:03X}{len(data)}{data.hex().upper()}\r".encode()


class FakeSlcanDevice:
    """One SLCAN connection on 127.0.0.1: sends `script` (bytes, or a pause in seconds), keeps
    what it receives, and closes when told."""

    def __init__(self, script):
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.received = bytearray()
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._serve, args=(script,), daemon=True)
        self.thread.start()

    def _serve(self, script):
        conn, _ = self.server.accept()
        conn.settimeout(0.05)
        for step in script:
            if isinstance(step, bytes):
                conn.sendall(step)
            else:
                self._receive(conn, time.monotonic() + step)
        while not self.done.is_set():
            self._receive(conn, time.monotonic() + 0.05)
        conn.close()
        self.server.close()

    def _receive(self, conn, until):
        while time.monotonic() < until:
            try:
                self.received += conn.recv(4096)
            except TimeoutError:
                pass


def test_the_bridge_counts_and_skips_what_it_cannot_decode():
    fault = fault_record_frame(protocol.MCU_FAULT_HARDFAULT, 0x100, 1, session=0)
    device = FakeSlcanDevice([0.3, *MALFORMED, 0.3, NOT_TEXT, 0.5, _slcan(*fault), 0.3])
    bus = can.Bus(
        interface="slcan",
        channel=f"socket://127.0.0.1:{device.port}",
        bitrate=1_000_000,
        sleep_after_open=0,
    )
    url = lcm_url(free_udp_port())
    bridge = CanBridge(bus, url, "H_", node=NODE)
    t = lcmtypes.load()
    run = t.run_control_t()
    run.command, run.trajectory = protocol.CMD_RUN, -1  # CONFIG_A's trajectory is 0..255
    sensors = t.sensors_t()
    sensors.seq, sensors.encoder = 7, [1, 2, 3]
    hostile = [
        ("H_BENCH", t.bench_info_t()._get_packed_fingerprint() + bytes(9)),
        ("H_RUN", run.encode()[:-3]),
        ("H_RUN", run.encode()),
        ("H_PATH", t.path_t()._get_packed_fingerprint() + b"\x7f\xff\xff\xff" * 6),
        ("H_SENSORS", sensors.encode() + b"\0"),
        ("H_SENSORS", sensors.encode()),  # sound: it must still reach the bus
    ]

    def publish():
        time.sleep(0.5)
        lc = lcm.LCM(url)
        for channel, data in hostile:
            lc.publish(channel, data)
            time.sleep(0.02)

    sender = threading.Thread(target=publish, daemon=True)
    sender.start()
    try:
        counts = bridge.run(2.5)
    finally:
        device.done.set()
        bus.shutdown()
    sender.join(timeout=5)
    assert not bridge.closed
    assert counts["fault_records"] == 1, counts  # read after every malformed line
    # 3 malformed lines, one not text, 5 LCM messages
    assert counts["bad_frames"] == 3 + 1 + 5, counts
    sensors_id = (NODE << can_frames.NODE_SHIFT) | 2
    assert f"t{sensors_id:03X}8".encode() in device.received, bytes(device.received)
