"""The flashable STM32F405 image (build/firmware/stm32f405/) in QEMU's netduinoplus2, which models
no bxCAN: the CAN driver's bounded waits end, it reports itself absent, and the link runs on USART2
alone, in SLCAN framing. Frames built by the Python Encoder are decoded by the image's C codec: it
learns the run's session from SESSION while no run is live, then checks and seals every CRC with
it; and the flashable board refuses a fault trigger, counting it."""

import re
import shutil
import socket
import subprocess
import time

import pytest

from fw_testlib import FW_BUILD
from omnitrack.messages import can_frames, lcmtypes, protocol

ELF = FW_BUILD / "stm32f405" / "omnitrack-fw.elf"
NODE = 1
CCM = range(0x10000000, 0x10000000 + 64 * 1024)


def _uses_the_ccm() -> bool:
    out = subprocess.run(
        ["arm-none-eabi-readelf", "-SW", str(ELF)], capture_output=True, text=True, check=True
    ).stdout
    for line in out.splitlines():
        m = re.match(r"\s*\[\s*\d+\]\s+\S+\s+\S+\s+([0-9a-f]{8})\s+[0-9a-f]+\s+([0-9a-f]+)", line)
        if m and int(m.group(1), 16) in CCM and int(m.group(2), 16) > 0:
            return True
    return False


pytestmark = pytest.mark.skipif(
    shutil.which("qemu-system-arm") is None or not ELF.is_file(),
    reason="needs qemu-system-arm and the STM32F405 image (make deps firmware)",
)


class Board:
    """The image in QEMU, USART2 on a TCP socket: SLCAN lines in and out."""

    def __init__(self):
        if _uses_the_ccm():
            pytest.skip("the image places state in the CCM, which QEMU 7.2's netduinoplus2 lacks")
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        self.qemu = subprocess.Popen(
            [
                "qemu-system-arm",
                "-M",
                "netduinoplus2",
                "-display",
                "none",
                "-monitor",
                "none",
                "-serial",
                "null",
                "-serial",
                f"tcp:127.0.0.1:{port},server=on,wait=on",
                "-kernel",
                str(ELF),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + 10.0
        while True:
            try:
                self.sock = socket.create_connection(("127.0.0.1", port), timeout=0.5)
                break
            except OSError:
                if time.monotonic() > deadline or self.qemu.poll() is not None:
                    raise
                time.sleep(0.05)
        self.sock.settimeout(0.05)
        self.buf = b""
        # What reaches USART2 before the link has set it up is lost: wait for its first heartbeat.
        assert self.heartbeat(0, seconds=10.0) is not None, "the image sent no heartbeat"

    def send(self, frames) -> None:
        text = b""
        for fid, data in frames:
            text += f"t{fid:03X}{len(data)}{data.hex().upper()}\r".encode()
        self.sock.sendall(text)

    def lines(self, seconds: float):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                self.buf += self.sock.recv(4096)
            except TimeoutError:
                pass
            while b"\r" in self.buf:
                line, self.buf = self.buf.split(b"\r", 1)
                yield line

    def heartbeat(self, session: int, until=lambda hb: True, seconds: float = 3.0) -> dict | None:
        """The first HEARTBEAT of the node whose CRC holds under `session` and that satisfies
        `until` (the ones queued before it are passed over), or None."""
        for line in self.lines(seconds):
            if line[:1] != b"t" or len(line) < 5:
                continue
            fid, n = int(line[1:4], 16), int(line[4:5])
            decoded = can_frames.decode(fid, bytes.fromhex(line[5 : 5 + 2 * n].decode()), session)
            if decoded and decoded[0] == "HEARTBEAT" and decoded[1] == NODE and until(decoded[2]):
                return decoded[2]
        return None

    def close(self) -> None:
        self.sock.close()
        self.qemu.kill()
        self.qemu.wait(timeout=5)


@pytest.fixture
def board():
    b = Board()
    yield b
    b.close()


def _start(session: int):
    run = lcmtypes.load().run_control_t()
    run.command, run.scenario, run.robust, run.trajectory = protocol.CMD_RUN, "q", 1, 2
    run.t0, run.start_time, run.u_limit, run.x0 = 150.0, 0.0, 1.0, [0.0, 0.0, 0.0]
    run.session = session
    return run


def test_without_bxcan_the_link_runs_on_the_usart(board):
    board.sock.sendall(b"V\r")
    assert b"V1013" in list(board.lines(2.0))
    hb = board.heartbeat(0)
    assert hb is not None, "no heartbeat on USART2 within 3 s"
    assert (hb["state"], hb["refused"]) == (0, 0)


def test_the_image_learns_the_session_from_the_bench_and_refuses_a_fault_trigger(board):
    s1 = 0x2BAD_5EED
    enc = can_frames.Encoder(node=NODE, session=s1)
    frames = enc.run_control(_start(s1), tag=9)
    board.send(frames[1:])  # the configuration alone: its CRCs do not hold under session 0
    hb = board.heartbeat(0, until=lambda hb: hb["refused"] == 5)
    assert hb is not None and hb["state"] == 0 and hb["last_refusal"] == 3  # crc; not configured
    board.send(enc.run_control(_start(s1), tag=10))  # SESSION first, as the bench sends it
    hb = board.heartbeat(s1, until=lambda hb: hb["state"] != 0)  # once ARM has been taken
    assert hb is not None, "no heartbeat of a configured board sealed under the announced session"
    # configured (1), nothing more refused; or the failsafe already (4): no bench heartbeat comes,
    # and the watchdog's 100 ms of board time pass in 10 ms under QEMU, whose SysTick runs fast
    assert hb["state"] in (1, 4) and hb["refused"] == 5
    board.heartbeat(s1, seconds=0.2)
    assert board.heartbeat(0, seconds=0.5) is None  # none under the old one
    # a flashable board does not fault on request: refused, reason 6
    board.send([enc.fault_trigger(protocol.MCU_FAULT_HARDFAULT)])
    hb = board.heartbeat(s1, until=lambda hb: hb["refused"] == 6)
    assert hb is not None and hb["last_refusal"] == 6
    # configured, not live (no sample answered, as the protocol counts it): another run may begin
    s2 = 0x0C0F_FEE0
    other = can_frames.Encoder(node=NODE, session=s2)
    other.counters = dict(enc.counters)  # fresh alive counters, as a new bench run's would be
    board.send(other.run_control(_start(s2), tag=11))
    assert board.heartbeat(s2) is not None
