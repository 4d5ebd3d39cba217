"""A gateway between a CAN-attached controller and LCM (`omnitrack can bridge`): what the
controller sends (BRIDGES, TEL_*) appears as the bench's LCM channels <prefix>ACTUATORS and
<prefix>TELEMETRY, so lcm-spy, lcm-logger and `omnitrack log` watch a real MCU live, and a fault
record it reports after a reset (FAULT_RECORD) as <prefix>CONTROLLER_FAULT (controller_fault_t);
what a bench publishes on LCM (<prefix>RUN, <prefix>PATH, <prefix>SENSORS) goes to the controller
as frames, a run's configuration and path each after the run's SESSION. So the LCM plant can
drive a controller on a CAN bus, through one more hop per step.
"""

import math
import threading
import time

import lcm

from omnitrack.design.formats import Q20
from omnitrack.errors import InputError
from omnitrack.messages import can_frames, lcmtypes, protocol
from omnitrack.messages.registry import decode_exact

Q10 = 1024.0  # TEL_STEP's U_H, Q1.10
Q11 = 2048.0  # TEL_U's u, Q4.11
Q12 = 4096.0  # TEL_DESIRED's and TEL_ESTIMATE's theta, Q3.12
Q14 = 16384.0  # their x and y, Q3.14
NAN = float("nan")


class CanBridge:
    def __init__(self, bus, lcm_url: str, prefix: str, node: int = 1, pwm_period: int = 4096):
        if not (isinstance(pwm_period, int) and pwm_period > 0):
            raise InputError(f"the PWM period must be a positive integer, got {pwm_period!r}")
        self.bus, self.prefix, self.node, self.period = bus, prefix, node, pwm_period
        self.lc = lcm.LCM(lcm_url)
        self.types = lcmtypes.load()
        self.encoder = can_frames.Encoder(node=node)
        self.counts = {
            "to_lcm": 0,
            "to_can": 0,
            "bad_frames": 0,
            "send_failed": 0,
            "fault_records": 0,
        }
        self.closed = False  # the CAN side closed the link (a controller that stopped)
        self._stop = threading.Event()
        self._act = None  # the last BRIDGES as actuators_t, waiting for its TEL_STEP
        self._compare = [0, 0, 0]
        self._seq = 0  # the last SENSORS seq sent: BRIDGES carry its low 8 bits
        self._slow: dict = {}
        self._tick = None  # a clock tick sent: its BRIDGES answer waits for the HEARTBEAT after it
        self.period_us = 1000  # the control period, from the bench's BENCH message
        # The run's session: the bench's RUN carries it; the frames carry it in their CRCs.
        self.session = 0
        for name in ("RUN", "PATH", "SENSORS", "BENCH"):
            self.lc.subscribe(prefix + name, self._from_lcm)

    def _send(self, frames) -> None:
        import can

        for fid, data in frames:
            try:
                self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            except can.CanError:
                self.counts["send_failed"] += 1  # the controller went away; run() ends
                self._stop.set()
                return
            self.counts["to_can"] += 1

    def _from_lcm(self, channel: str, data: bytes) -> None:
        name = channel[len(self.prefix) :]
        try:
            if name == "BENCH":
                info = decode_exact(self.types.bench_info_t, data)
                if math.isfinite(info.control_period_s) and 0 < info.control_period_s < 10:
                    self.period_us = max(1, round(info.control_period_s * 1e6))
            elif name == "RUN":
                m = decode_exact(self.types.run_control_t, data)
                self.session = m.session
                self.encoder.session = m.session & 0xFFFFFFFF
                frames = self.encoder.run_control(m, m.steps & 0xFFFF)
                self._send(frames)
            elif name == "PATH":
                path = decode_exact(self.types.path_t, data)
                self._send([self.encoder.session_frame(), *self.encoder.path(path)])
            else:
                m = decode_exact(self.types.sensors_t, data)
                if m.seq == protocol.SENSORS_TICK_SEQ:
                    step = max(0, round(m.utime / self.period_us))
                    self._tick = m.utime
                    self._send([self.encoder.frame("TICK", step=step & 0xFFFF)])
                    return
                self._seq = m.seq
                enc = [e & 0xFFFF for e in m.encoder]
                self._send(
                    [
                        self.encoder.frame(
                            "SENSORS",
                            encoder0=enc[0],
                            encoder1=enc[1],
                            encoder2=enc[2],
                            step=m.seq & 0xFF,
                        )
                    ]
                )
        except (ValueError, InputError):
            # a message that is not one of its channel's type (MalformedMessage), or whose
            # values no frame can carry, is dropped
            self.counts["bad_frames"] += 1

    def _publish(self, name: str, msg) -> None:
        msg.session = self.session
        self.lc.publish(self.prefix + name, msg.encode())
        self.counts["to_lcm"] += 1

    def _from_can(self, frame_id: int, data: bytes) -> None:
        decoded = can_frames.decode(frame_id, data, self.session)
        if decoded is None:
            self.counts["bad_frames"] += 1
            return
        name, node, sig = decoded
        if node != self.node:
            return
        if name == "BRIDGES":
            a = self.types.actuators_t()
            mag = [sig["compare0"], sig["compare1"], sig["compare2"]]
            d = [sig["direction0"], sig["direction1"], sig["direction2"]]
            c = [di * m for di, m in zip(d, mag)]
            a.utime, a.seq = 0, (self._seq & ~0xFF) | sig["step"]
            a.duty_q20 = [round(v * Q20 / self.period) for v in c]
            a.pwm_compare = [min(m, self.period) for m in mag]
            a.direction = d
            if self._tick is not None:
                a.utime, a.seq = self._tick, protocol.ACTUATORS_UNSOLICITED_SEQ
            self._act, self._compare = a, c
        elif name == "FAULT_RECORD":
            record = can_frames.fault_record(sig)
            if record is None:
                self.counts["bad_frames"] += 1  # an exception no fault handler records
                return
            f = self.types.controller_fault_t()
            f.utime, f.seq = self._seq * self.period_us, -1
            f.kind, f.exception = record["kind"], record["exception"]
            f.cfsr, f.forced = record["cfsr"], record["forced"]
            self.counts["fault_records"] += 1
            self._publish("CONTROLLER_FAULT", f)
        elif name == "HEARTBEAT" and self._act is not None and self._tick is not None:
            # a tick's answer: the firmware's status follows it in a HEARTBEAT, not a TEL_STEP
            a, self._act, self._tick = self._act, None, None
            a.status = sig["status"]
            self._publish("ACTUATORS", a)
        elif name in ("TEL_DESIRED", "TEL_ESTIMATE"):
            self._slow[name] = [sig["x"] / Q14, sig["y"] / Q14, sig["th"] / Q12]
        elif name == "TEL_U" and self._act is not None:
            # the slow frames describe the step whose BRIDGES came, and whose TEL_STEP follows
            self._slow["u"] = [sig["u0"] / Q11, sig["u1"] / Q11, sig["u2"] / Q11]
        elif name == "TEL_CLOCK" and self._act is not None:
            self._slow["lag"] = sig["lag"] * 1e-6
        elif name == "TEL_STEP" and self._act is not None:
            a, self._act = self._act, None
            a.status = sig["status"]
            self._publish("ACTUATORS", a)
            t = self.types.telemetry_t()
            t.utime, t.seq, t.status = a.utime, a.seq, sig["status"]
            slow = "u" in self._slow
            t.x_d = self._slow.get("TEL_DESIRED", [NAN] * 3) if slow else [NAN] * 3
            t.x_est = self._slow.get("TEL_ESTIMATE", [NAN] * 3) if slow else [NAN] * 3
            t.u = self._slow.get("u", [NAN] * 3) if slow else [NAN] * 3
            t.v_d = t.a_d = t.v_est = [NAN] * 3
            t.time_lag = self._slow.get("lag", NAN)  # slow steps carry it
            t.e = [d - x for d, x in zip(t.x_d, t.x_est)]
            if slow:
                t.e[2] = math.remainder(t.e[2], 2 * math.pi)
            t.u_h = [sig["u_h0"] / Q10, sig["u_h1"] / Q10, sig["u_h2"] / Q10]
            t.duty = [v / self.period for v in self._compare]
            self._publish("TELEMETRY", t)
            self._slow = {}

    def run(self, duration_s: float | None = None) -> dict:
        """Bridges until stop() or duration_s; returns the counts."""
        lcm_thread = threading.Thread(target=self._lcm_loop, daemon=True)
        lcm_thread.start()
        end = None if duration_s is None else time.monotonic() + duration_s
        import can

        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            try:
                msg = self.bus.recv(0.05)
            except (ValueError, IndexError):
                # a malformed SLCAN line ("t12", "tXYZ8..."): python-can's parser refuses it and
                # has already dropped it
                self.counts["bad_frames"] += 1
                continue
            except can.CanError as exc:
                if isinstance(exc.__cause__, UnicodeDecodeError) and self._flush():
                    self.counts["bad_frames"] += 1
                    continue
                self.closed = True  # an SLCAN device that exits closes its end
                break
            if msg is not None and not (msg.is_extended_id or msg.is_remote_frame):
                self._from_can(msg.arbitration_id, bytes(msg.data))
        self._stop.set()
        lcm_thread.join(timeout=1.0)
        return dict(self.counts)

    def _flush(self) -> bool:
        """Drops a line that is not text, which python-can's slcan keeps in its buffer (failing
        every read after it), with what is pending; False if the link cannot."""
        import can

        flush = getattr(self.bus, "flush", None)
        if flush is None:
            return False
        try:
            flush()
        except can.CanError:
            return False
        return True

    def _lcm_loop(self) -> None:
        while not self._stop.is_set():
            self.lc.handle_timeout(50)

    def stop(self) -> None:
        self._stop.set()
