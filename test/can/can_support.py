"""Shared pieces of the CAN tests: the firmware's CAN build as an SLCAN device, and python-can
connections to it."""

import subprocess
from pathlib import Path

import can
import pytest

from omnitrack.hil.target import posix_firmware
from omnitrack.messages import can_frames

FIRMWARE_CAN = posix_firmware("posix-can")
NODE = 1


class SlcanDevice:
    """omnitrack-fw-can serving SLCAN on a free port of 127.0.0.1."""

    def __init__(self, *extra: str):
        if not FIRMWARE_CAN.exists():
            pytest.fail(f"{FIRMWARE_CAN} is not built; run `make`")
        self.proc = subprocess.Popen(
            # Frames paced by hand: no link watchdog (its own tests: test/hil/test_hil_faults.py).
            [str(FIRMWARE_CAN), "--slcan-listen", "0", "--link-timeout-ms", "0", *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        line = self.proc.stdout.readline()
        assert line.startswith("listening 127.0.0.1:"), line
        self.port = int(line.rsplit(":", 1)[1])
        self.url = f"socket://127.0.0.1:{self.port}"

    def bus(self) -> can.BusABC:
        return can.Bus(interface="slcan", channel=self.url, bitrate=1_000_000, sleep_after_open=0)

    def stop(self, timeout=5.0) -> tuple[int, str]:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            _, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        return self.proc.returncode, err


def send(bus, frames) -> None:
    for fid, data in frames:
        bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))


def receive_until(bus, name: str, timeout_s: float = 2.0, node: int = NODE):
    """Frames until one named `name` arrives; returns (all decoded, the match or None)."""
    import time

    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = bus.recv(0.05)
        if msg is None:
            continue
        decoded = can_frames.decode(msg.arbitration_id, bytes(msg.data))
        if decoded is None:
            continue
        seen.append(decoded)
        if decoded[0] == name and decoded[1] == node:
            return seen, decoded
    return seen, None


ROOT = Path(__file__).resolve().parents[2]
SOURCE_DBC = ROOT / "hil" / "msg" / "omnitrack.dbc"
