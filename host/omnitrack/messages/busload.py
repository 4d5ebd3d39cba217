"""Worst-case load of the CAN bus from the DBC: each frame's length with the most bit stuffing
a classic 11-bit frame can have, times its rate, over the bit rate.

Rates come from the DBC's GenMsgCycleTime, in ms at the 1 kHz loop: 1 is every control period,
10 the slow telemetry (every `telemetry_every` periods), and any other value a period of its
own (HEARTBEAT, 100 ms); 0 or none, a frame sent only when a run starts or ends.
"""

from dataclasses import dataclass

from omnitrack.errors import InputError
from omnitrack.messages import can_frames

PER_STEP_MS = 1
SLOW_MS = 10


def worst_case_bits(n_bytes: int) -> int:
    """Bits on the wire of a classic CAN 2.0A data frame of n_bytes, with worst-case stuffing:
    47 bits of framing and 8 n of data, and a stuff bit per 4 of the 34 + 8 n stuffed bits
    (SOF to CRC) after the first."""
    if not 0 <= n_bytes <= 8:
        raise InputError(f"a classic CAN frame has 0 to 8 data bytes, not {n_bytes}")
    return 8 * n_bytes + 47 + (34 + 8 * n_bytes - 1) // 4


@dataclass
class Row:
    name: str
    length: int
    bits: int
    rate_hz: float

    @property
    def bits_per_s(self) -> float:
        return self.bits * self.rate_hz


def rows(loop_hz: float = 1000.0, telemetry_every: int = 10) -> list[Row]:
    if not (loop_hz > 0 and telemetry_every >= 0):
        raise InputError("the loop rate must be > 0 and telemetry_every >= 0")
    out = []
    for m in can_frames.database().messages:
        cycle = m.cycle_time or 0
        if cycle == PER_STEP_MS:
            rate = loop_hz
        elif cycle == SLOW_MS:
            rate = loop_hz / telemetry_every if telemetry_every else 0.0
        elif cycle > 0:
            rate = 1000.0 / cycle
        else:
            rate = 0.0
        out.append(Row(m.name, m.length, worst_case_bits(m.length), rate))
    return out


def table(loop_hz: float, telemetry_every: int, bitrate: int) -> str:
    """The per-frame table and the total, as `omnitrack can busload` prints it."""
    if bitrate <= 0:
        raise InputError("the bit rate must be > 0")
    lines = [f"{'frame':<14}{'bytes':>6}{'bits':>6}{'rate Hz':>10}{'load %':>9}"]
    total = 0.0
    for r in rows(loop_hz, telemetry_every):
        total += r.bits_per_s
        lines.append(
            f"{r.name:<14}{r.length:>6}{r.bits:>6}{r.rate_hz:>10.1f}"
            f"{100 * r.bits_per_s / bitrate:>9.2f}"
        )
    lines.append(f"{'total':<14}{'':>6}{'':>6}{'':>10}{100 * total / bitrate:>9.2f}")
    lines.append(
        f"worst case at {bitrate / 1e6:g} Mbit/s, {loop_hz:g} Hz loop, slow telemetry every "
        f"{telemetry_every} steps: {100 * total / bitrate:.1f} % of the bus"
    )
    return "\n".join(lines)


def total_fraction(
    loop_hz: float = 1000.0, telemetry_every: int = 10, bitrate: int = 1_000_000
) -> float:
    return sum(r.bits_per_s for r in rows(loop_hz, telemetry_every)) / bitrate
