"""Shared pieces of the CAN tests: the firmware's CAN build as an SLCAN device, and python-can
connections to it."""

import os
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

    def __init__(self, *extra: str, session: int | None = None):
        if not FIRMWARE_CAN.exists():
            pytest.fail(f"{FIRMWARE_CAN} is not built; run `make`")
        env = dict(os.environ)
        env.pop("OMNITRACK_SESSION", None)
        if session is not None:  # pinned, as the bench pins every run's
            env["OMNITRACK_SESSION"] = f"{session:016x}"
        self.proc = subprocess.Popen(
            # Frames paced by hand: no link watchdog (its own tests: test/hil/test_hil_faults.py).
            [str(FIRMWARE_CAN), "--slcan-listen", "0", "--link-timeout-ms", "0", *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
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


def receive_until(bus, name: str, timeout_s: float = 2.0, node: int = NODE, session: int = 0):
    """Frames until one named `name` arrives, their CRCs checked under `session`; returns (all
    decoded, the match or None)."""
    import time

    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = bus.recv(0.05)
        if msg is None:
            continue
        decoded = can_frames.decode(msg.arbitration_id, bytes(msg.data), session)
        if decoded is None:
            continue
        seen.append(decoded)
        if decoded[0] == name and decoded[1] == node:
            return seen, decoded
    return seen, None


ROOT = Path(__file__).resolve().parents[2]
# the whole DBC: hil/msg/omnitrack.dbc with the run fields of hil/msg/run.toml
SOURCE_DBC = ROOT / "build" / "gen" / "msg" / "omnitrack.dbc"


def fault_record_frame(kind, cfsr, forced, session, node=NODE):
    """A FAULT_RECORD as a controller's link sends one (firmware/can/ot_can_codec.c), packed by
    hand so that any kind can be tried, sealed under `session`."""
    fid = (node << 5) | can_frames.database().get_message_by_name("FAULT_RECORD").frame_id
    data = bytearray(8)
    data[0] = kind
    data[1:5] = cfsr.to_bytes(4, "little")
    data[5] = forced
    data[7] = can_frames.crc8(fid, bytes(data[:7]), session)
    return fid, bytes(data)
