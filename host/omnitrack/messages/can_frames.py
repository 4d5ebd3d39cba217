"""The CAN frames of hil/msg/omnitrack.dbc as the bench builds and reads them, through cantools'
database: the run's SESSION, its configuration (CONFIG_A..D, then ARM), a waypoint path
(PATH_BEGIN, PATH_DATA, PATH_END), a timing plan (PLAN_BEGIN, PLAN_DATA, PLAN_END), STOP,
FAULT_TRIGGER, and the decoding of any frame (a
FAULT_RECORD's fields named by fault_record). Control frames get their alive counter and their
CRC-8 (SAE J1850, over the identifier's two bytes and the payload) here; no bit is packed by hand.

The configuration's numbers are rounded exactly as the firmware's LCM link rounds run_control_t,
so that a run gives the same commands over either link.
"""

import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cantools
from crccheck.crc import Crc8SaeJ1850  # type: ignore[import-untyped]

from omnitrack import builddir
from omnitrack.design.formats import Q20, Q28
from omnitrack.errors import InputError
from omnitrack.messages import protocol, run_fields

NODE_SHIFT = 5
CMD_MASK = 0x1F
NODE_MAX = 0x7FF >> NODE_SHIFT  # 63: an 11-bit identifier (OT_CAN_NODE_MAX in the firmware)
S24 = 1 << 23
WORDS_PER_SEGMENT = 19  # duration_us, then 6 coefficients of x, y and theta
CONTROL = (
    "STOP",
    "ARM",
    "BENCH_ALIVE",
    "TICK",
    "SENSORS",
    "BRIDGES",
    "CONFIG_A",
    "CONFIG_B",
    "CONFIG_C",
    "CONFIG_D",
    "PATH_BEGIN",
    "PATH_DATA",
    "PATH_END",
    "PLAN_BEGIN",
    "PLAN_DATA",
    "PLAN_END",
    "HEARTBEAT",
    "SESSION",
    "FAULT_TRIGGER",
    "FAULT_RECORD",
    # the telemetry: sealed the same way, so that a frame of no session is told from the run's
    "TEL_STEP",
    "TEL_DESIRED",
    "TEL_ESTIMATE",
    "TEL_U",
    "TEL_CLOCK",
    "FACTS_A",
    "FACTS_B",
)
_databases: dict[Path, Any] = {}


def dbc_path() -> Path:
    return builddir.path("gen", "can", "omnitrack.dbc")


def database() -> Any:
    path = dbc_path()
    db = _databases.get(path)
    if db is None:
        if not path.is_file():
            raise InputError(f"no CAN database at {path}; {builddir.MAKE_HINT}")
        db = _databases[path] = cantools.database.load_file(str(path))
    return db


def frame_id(node: int, message: str) -> int:
    return (node << NODE_SHIFT) | database().get_message_by_name(message).frame_id


def crc8(frame_id_: int, payload: bytes, session: int = 0) -> int:
    """CRC-8 SAE J1850 over the run's session (low 32 bits, little-endian; none for 0), the
    identifier and the payload: a frame of another run fails it (firmware/can/ot_can_e2e.h)."""
    data_id = (session & 0xFFFFFFFF).to_bytes(4, "little") if session & 0xFFFFFFFF else b""
    return Crc8SaeJ1850.calc(data_id + bytes([frame_id_ & 0xFF, frame_id_ >> 8]) + payload)


def llround(x: float) -> int:
    """C's llround: to nearest, halves away from zero, exactly (x - floor(x) is exact here)."""
    r = math.floor(abs(x))
    r += 1 if abs(x) - r >= 0.5 else 0
    return -r if x < 0 else r


def to_q20(v: float) -> int:
    if not math.isfinite(v):
        return 0
    s = v * Q20
    return 2**31 - 1 if s > 2147483647.0 else (-(2**31) if s < -2147483648.0 else llround(s))


def to_q28_angle(rad: float) -> int:
    return (
        llround(math.remainder(rad, 2.0 * 3.14159265358979323846) * Q28)
        if math.isfinite(rad)
        else 0
    )


def to_us(s: float) -> int:
    return llround(s * 1e6) if math.isfinite(s) and abs(s) < 1e12 else -(2**63) // 2


@dataclass
class Encoder:
    """Builds the bench's frames for one node, each control frame with the next alive counter."""

    node: int = 1
    counters: dict = field(default_factory=dict)
    session: int = 0  # the run's identifier, folded into every CRC

    def __post_init__(self):
        if not (isinstance(self.node, int) and 0 <= self.node <= NODE_MAX):
            raise InputError(f"CAN node id must be 0..{NODE_MAX}, got {self.node!r}")

    def frame(self, message: str, **signals) -> tuple[int, bytes]:
        m = database().get_message_by_name(message)
        fid = (self.node << NODE_SHIFT) | m.frame_id
        names = {s.name for s in m.signals}
        if "counter" in names:
            self.counters[message] = (self.counters.get(message, 0) + 1) & 0x0F
            signals["counter"] = self.counters[message]
        if "crc" in names:
            signals["crc"] = 0
        try:
            data = bytearray(m.encode(signals, scaling=False, strict=True))
        except cantools.database.EncodeError as exc:  # a value its signal cannot carry
            raise InputError(f"CAN frame {message}: {exc}") from None
        if "crc" in names:
            data[-1] = crc8(fid, bytes(data[:-1]), self.session)
        return fid, bytes(data)

    def configuration(
        self,
        *,
        robust: bool,
        trajectory: int,
        t0_s: float,
        start_s: float,
        u_limit: float,
        x0,
        tag: int,
        where: str,
        options: dict | None = None,
    ) -> list[tuple[int, bytes]]:
        """CONFIG_A..D and ARM for a run, refusing what the frames cannot carry. `options`: the
        run options by name (hil/msg/run.toml); one not given travels as its default."""
        values = run_fields.resolve({}, run_fields.check(options or {}, where))
        carried: dict[str, dict[str, int]] = {
            f: {} for f in ("CONFIG_A", "CONFIG_B", "CONFIG_C", "CONFIG_D")
        }
        for o in run_fields.OPTIONS:
            carried[o.can_frame][o.name] = o.wire(values[o.name])
        t0_us, start_us = to_us(t0_s), to_us(start_s)
        x, y, th = to_q20(x0[0]), to_q20(x0[1]), to_q28_angle(x0[2])
        if not 0 <= t0_us < 2**32:
            raise InputError(f"{where}: t0 of {t0_s} s does not fit CONFIG_B (0 to 4294 s)")
        if start_us % 1000 or not -(2**15) <= start_us // 1000 < 2**15:
            raise InputError(
                f"{where}: a start time of {start_s} s does not fit CONFIG_B (whole ms, 32 s)"
            )
        if not (-S24 <= x < S24 and -S24 <= y < S24):
            raise InputError(f"{where}: a start pose beyond 8 m does not fit CONFIG_C")
        return [
            self.frame(
                "CONFIG_A",
                trajectory=trajectory,
                robust=int(robust),
                u_limit=to_q20(u_limit),
                **carried["CONFIG_A"],
            ),
            self.frame("CONFIG_B", t0=t0_us, start=start_us // 1000, **carried["CONFIG_B"]),
            self.frame("CONFIG_C", x0_x=x, x0_y=y, **carried["CONFIG_C"]),
            self.frame("CONFIG_D", x0_th=th, tag=tag, **carried["CONFIG_D"]),
            self.frame("ARM", tag=tag),
        ]

    def session_frame(self) -> tuple[int, bytes]:
        """SESSION: the run's session (its low 32 bits), sealed under that session itself, so a
        controller that could not be told it in advance (an MCU) learns it before the frames that
        carry it in their CRCs. Sent before every configuration and every path."""
        return self.frame("SESSION", session=self.session & 0xFFFFFFFF)

    def run_control(self, m, tag: int) -> list[tuple[int, bytes]]:
        """The frames of a decoded run_control_t: SESSION, the configuration and ARM for a start,
        STOP for a stop, none for another command."""
        if m.command == protocol.CMD_RUN:
            return [self.session_frame()] + self.configuration(
                robust=bool(m.robust),
                trajectory=m.trajectory,
                t0_s=m.t0,
                start_s=m.start_time,
                u_limit=m.u_limit,
                x0=m.x0,
                tag=tag,
                where=f"scenario {m.scenario}",
                options={o.name: o.from_lcm(getattr(m, o.name)) for o in run_fields.OPTIONS},
            )
        return [self.stop()] if m.command == protocol.CMD_STOP else []

    def path(self, path_msg) -> list[tuple[int, bytes]]:
        """PATH_BEGIN, one PATH_DATA per word and PATH_END for a path_t, with its CRC-32."""
        words = []
        for k in range(path_msg.n_segments):
            words.append(path_msg.duration_us[k])
            for axis in (path_msg.x_q20, path_msg.y_q20, path_msg.th_q20):
                words.extend(axis[k])
        crc = zlib.crc32(b"".join((w & 0xFFFFFFFF).to_bytes(4, "little") for w in words))
        frames = [self.frame("PATH_BEGIN", n_segments=path_msg.n_segments, path_crc=crc)]
        frames += [self.frame("PATH_DATA", chunk=i, word=w) for i, w in enumerate(words)]
        frames.append(self.frame("PATH_END", n_chunks=len(words)))
        return frames

    def plan(self, plan_msg) -> list[tuple[int, bytes]]:
        """PLAN_BEGIN, PLAN_DATA with two knots each (the last of an odd count with one), and
        PLAN_END with the rates' CRC-32, for a plan_t."""
        rates = list(plan_msg.rate_q14)
        frames = [self.frame("PLAN_BEGIN", n_knots=plan_msg.n_knots, knot_us=plan_msg.knot_us)]
        for i in range(0, len(rates), 2):
            pair = rates[i : i + 2] + [0]
            frames.append(self.frame("PLAN_DATA", index=i, rate0=pair[0], rate1=pair[1]))
        frames.append(self.frame("PLAN_END", plan_crc=plan_msg.crc32 & 0xFFFFFFFF))
        return frames

    def stop(self) -> tuple[int, bytes]:
        return self.frame("STOP", reason=0)

    def alive(self) -> tuple[int, bytes]:
        """The bench's heartbeat, which a timer-driven board's link watchdog waits for."""
        return self.frame("BENCH_ALIVE")

    def fault_trigger(self, kind: int) -> tuple[int, bytes]:
        """FAULT_TRIGGER: asks a processor-in-the-loop image to take the exception `kind`
        (protocol.MCU_FAULT_*); any other board refuses the frame and counts it."""
        if kind not in fault_kinds():
            raise InputError(
                f"a fault trigger's kind is one of {sorted(fault_kinds())}, not {kind!r}"
            )
        return self.frame("FAULT_TRIGGER", kind=kind)


def fault_kinds() -> dict[int, str]:
    """The exceptions FAULT_TRIGGER and FAULT_RECORD name, by number (protocol.MCU_FAULT_*)."""
    return {
        protocol.MCU_FAULT_HARDFAULT: "HardFault",
        protocol.MCU_FAULT_MEMMANAGE: "MemManage",
        protocol.MCU_FAULT_BUSFAULT: "BusFault",
        protocol.MCU_FAULT_USAGEFAULT: "UsageFault",
    }


def fault_record(signals: dict) -> dict | None:
    """A decoded FAULT_RECORD's fields: kind, the exception's name ("HardFault"), exception, its
    number, cfsr and forced, HFSR's FORCED bit; None for an exception number a fault handler does
    not record."""
    name = fault_kinds().get(int(signals.get("kind", -1)))
    if name is None:
        return None
    return {
        "kind": name,
        "exception": int(signals["kind"]),
        "cfsr": int(signals["cfsr"]),
        "forced": int(signals["forced"]),
    }


def decode(frame_id_: int, data: bytes, session: int | None = 0) -> tuple[str, int, dict] | None:
    """(message name, node, raw signals) of a frame of the DBC, or None for one it does not
    know or whose length or CRC (for the run's session) is wrong. session None: the CRC is not
    checked (a log whose run is unknown). A SESSION frame is checked under the session it
    announces, whatever the run's."""
    if not 0 <= frame_id_ <= 0x7FF:  # an 11-bit identifier: a log may claim any number
        return None
    try:
        m = database().get_message_by_frame_id(frame_id_ & CMD_MASK)
    except KeyError:
        return None
    if len(data) != m.length:
        return None
    try:
        signals: dict = dict(m.decode(bytes(data), scaling=False))
    except cantools.database.DecodeError:
        return None
    if session is not None and m.name in CONTROL:
        sealed = signals["session"] if m.name == "SESSION" else session
        if data[-1] != crc8(frame_id_, bytes(data[:-1]), sealed):
            return None
    return m.name, frame_id_ >> NODE_SHIFT, signals
