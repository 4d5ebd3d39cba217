"""The CAN transport: the firmware's commands travel between it and the plant as the frames of
hil/msg/omnitrack.dbc; the bench's own messages reach the plant over LCM as in an LCM run, so the
log holds the same channels. What the bench says to the firmware (the run's configuration, a
path, the stop) it sends as CAN frames through python-can.

Interfaces:
- `slcan` (the default): the firmware is an SLCAN device on a TCP port of 127.0.0.1, which
  the plant and python-can's slcan interface (socket://127.0.0.1:PORT) both connect to; every
  connection is a node of the one bus. This needs no kernel support, so CI uses it.
- `socketcan`: a SocketCAN interface (vcan0, can0) that the firmware, the plant and python-can
  all open.
"""

import socket
import subprocess
import threading
import time
import zlib
from pathlib import Path
from typing import Any

from omnitrack.errors import InputError
from omnitrack.hil.lcm_transport import LcmTransport
from omnitrack.hil.transport import Transport
from omnitrack.messages import can_dbc, can_frames, lcmtypes, protocol

INTERFACES = ("slcan", "socketcan")
DBC_NAME = "run.can.dbc"


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening_on(pid: int, port: int) -> bool:
    """True once a TCP socket of `pid` listens on `port` (/proc/net/tcp state 0A)."""
    from omnitrack.hil.lcm_transport import _socket_inodes

    inodes = _socket_inodes(pid)
    try:
        with open("/proc/net/tcp") as f:
            next(f)
            for line in f:
                cols = line.split()
                if int(cols[1].split(":")[1], 16) == port and cols[3] == "0A" and cols[9] in inodes:
                    return True
    except OSError:
        pass
    return False


# A plan's hundreds of frames go in bursts of PLAN_BURST with a pause between: the STM32 image's
# receive ring holds 32 frames (firmware/boards/stm32f405/ot_stm32_can.c).
PLAN_BURST = 16
BURST_PAUSE_S = 0.004
PLAN_RESEND_S = 2.0


class CanTransport(Transport):
    carries_plans = True
    name = "can"
    firmware_variant = "posix-can"
    target_first = True
    can_trigger_faults = True

    def __init__(
        self,
        interface: str = "slcan",
        channel: str | None = None,
        node: int = 1,
        telemetry_every: int = 10,
        port: int | None = None,
    ):
        if interface not in INTERFACES:
            raise InputError(
                f"transport can: interface must be one of {', '.join(INTERFACES)}, "
                f"got {interface!r}"
            )
        if not (isinstance(node, int) and not isinstance(node, bool) and 0 <= node <= 63):
            raise InputError(f"transport can: node must be 0..63, got {node!r}")
        if not (isinstance(telemetry_every, int) and 0 <= telemetry_every <= 65535):
            raise InputError(
                f"transport can: telemetry_every must be 0..65535, got {telemetry_every!r}"
            )
        self.interface, self.node, self.telemetry_every = interface, node, telemetry_every
        # slcan with a channel: a serial port (a board's), which a hub serves on 127.0.0.1
        self.device: str | None = None
        if interface == "slcan":
            if channel is not None:
                if not channel or len(channel) > 255 or "\0" in channel:
                    raise InputError("transport can: slcan's channel is a serial port's path")
                self.device = channel
            self.port: int | None = free_tcp_port()
            self.channel = f"socket://127.0.0.1:{self.port}"
        else:
            if not channel or len(channel) > 15:
                raise InputError(
                    "transport can: socketcan needs --can-channel, an interface such as vcan0"
                )
            self.port, self.channel = None, channel
        self.lcm = LcmTransport(port)
        self.encoder = can_frames.Encoder(node=node)
        self.session = 0
        self.can_log: Path | None = None
        self._bus: Any = None
        self._reader: threading.Thread | None = None
        self._stop_reading = threading.Event()
        # what the bench heard; "fault_record" too once a FAULT_RECORD of its node arrives
        self.seen: dict[str, Any] = {
            "frames": 0,
            "heartbeats": 0,
            "refused": 0,
            "last_refusal": 0,
            "bad_frames": 0,
        }
        self._types: Any = None
        self._plan_due = 0.0  # when a plan's frames may go out again
        self._bridges_off: bool | None = None  # the last BRIDGES of the node heard: all off

    def set_session(self, session: int) -> None:
        self.session = session & 0xFFFFFFFF  # the frames carry the low 32 bits, in their CRCs
        self.encoder.session = self.session

    def prepare(self, out_dir: Path) -> None:
        self.can_log = Path(out_dir) / "run.can.log"
        # beside it, the DBC of this node: a tool that decodes with a DBC alone needs its ids
        can_dbc.write(self.node, Path(out_dir) / DBC_NAME)

    def plant_args(self, prefix: str) -> list[str]:
        spec = (
            f"slcan:127.0.0.1:{self.port}"
            if self.interface == "slcan"
            else f"socketcan:{self.channel}"
        )
        args = [*self.lcm.join_args(prefix), "--can", spec, "--node", str(self.node)]
        return args + (["--can-log", str(self.can_log)] if self.can_log else [])

    def target_args(self, prefix: str) -> list[str]:
        where = (
            ["--slcan-listen", str(self.port)]
            if self.interface == "slcan"
            else ["--socketcan", self.channel]
        )
        if self.device:
            where += ["--slcan-device", self.device]
        return [*where, "--node", str(self.node), "--telemetry-every", str(self.telemetry_every)]

    def join_args(self, prefix: str) -> list[str]:
        return self.plant_args(prefix)

    def wait_joined(self, proc: subprocess.Popen, timeout_s: float) -> bool:
        return self.lcm.wait_joined(proc, timeout_s)

    def watch(self, channel: str):
        return self.lcm.watch(channel)

    def wait_target_joined(self, proc: subprocess.Popen, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                return False
            if self.port is None or _listening_on(proc.pid, self.port):
                return True
            time.sleep(0.005)
        return False

    def _open_bus(self):
        if self._bus is None:
            import can

            try:
                if self.interface == "slcan":
                    self._bus = can.Bus(
                        interface="slcan",
                        channel=self.channel,
                        bitrate=1_000_000,
                        sleep_after_open=0,
                    )
                else:
                    self._bus = can.Bus(interface="socketcan", channel=self.channel)
            except (can.CanError, OSError, ValueError) as exc:
                raise InputError(
                    f"transport can: cannot open {self.interface} {self.channel}: {exc}"
                ) from None
            self._reader = threading.Thread(target=self._read, daemon=True)
            self._reader.start()
        return self._bus

    def _read(self) -> None:
        """Drains the bus for the run (a client that does not read loses frames), keeping what
        the firmware's heartbeats say and the last fault record it reports (a controller that
        reset after a fault: its exception, CFSR and HFSR's FORCED bit)."""
        while not self._stop_reading.is_set():
            try:
                msg = self._bus.recv(0.1)
            except (ValueError, IndexError):  # a malformed SLCAN line, which python-can drops
                self.seen["bad_frames"] += 1
                continue
            except Exception:  # the bus was shut down under the reader
                return
            if msg is None:
                continue
            self.seen["frames"] += 1
            decoded = can_frames.decode(msg.arbitration_id, bytes(msg.data), self.session)
            if decoded is None:
                self.seen["bad_frames"] += 1
            elif decoded[0] == "HEARTBEAT" and decoded[1] == self.node:
                self.seen["heartbeats"] += 1
                self.seen["refused"] = decoded[2]["refused"]
                self.seen["last_refusal"] = decoded[2]["last_refusal"]
            elif decoded[0] == "BRIDGES" and decoded[1] == self.node:
                sig = decoded[2]
                self._bridges_off = all(
                    sig[f"compare{i}"] == 0 and sig[f"direction{i}"] == 0 for i in range(3)
                )
            elif decoded[0] == "FAULT_RECORD" and decoded[1] == self.node:
                record = can_frames.fault_record(decoded[2])
                if record is None:
                    self.seen["bad_frames"] += 1  # an exception no fault handler records
                else:
                    # whether the last bridge command heard before it had every bridge off
                    self.seen["fault_record"] = {**record, "bridges_off": self._bridges_off}

    def _send(self, frames, burst: int | None = None) -> None:
        """The frames in order; with `burst`, a pause of BURST_PAUSE_S after each `burst` of them,
        so that a controller whose receive ring holds a few dozen frames drains it between."""
        import can

        bus = self._open_bus()
        for i, (fid, data) in enumerate(frames):
            if burst is not None and i and i % burst == 0:
                time.sleep(BURST_PAUSE_S)
            bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    def publish(self, channel: str, data: bytes) -> None:
        self.lcm.publish(channel, data)
        if self._types is None:
            self._types = lcmtypes.load()
        if channel.endswith("RUN"):
            m = self._types.run_control_t.decode(data)
            tag = zlib.crc32(channel.encode()) & 0xFFFF
            self._send(self.encoder.run_control(m, tag))
        elif channel.endswith("PLAN") and time.monotonic() >= self._plan_due:
            # Its hundreds of frames take a serial SLCAN link (the image's) longer than the
            # bench's repeats come, so it goes again only every PLAN_RESEND_S: the firmware
            # reports the plan it holds, and step 0 waits for it (hil/plant/src/facts.cpp).
            self._send(self.encoder.plan(self._types.plan_t.decode(data)), burst=PLAN_BURST)
            self._plan_due = time.monotonic() + PLAN_RESEND_S
        elif channel.endswith("PATH"):
            # the session first: a board that learns it from the bus checks the path's CRCs with it
            path = self._types.path_t.decode(data)
            self._send([self.encoder.session_frame(), *self.encoder.path(path)])

    def fault_seen(self) -> dict | None:
        return self.seen.get("fault_record")

    def trigger_target_fault(self) -> None:
        self._send([self.encoder.fault_trigger(protocol.MCU_FAULT_HARDFAULT)])

    def report(self) -> dict:
        """The CAN traffic the bench heard, and the refusals the firmware's heartbeats reported."""
        return {"can": dict(self.seen)}

    def release(self) -> None:
        self.lcm.release()

    def close(self) -> None:
        self._stop_reading.set()
        if self._reader is not None:
            self._reader.join(timeout=1.0)
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None
        self.lcm.close()
