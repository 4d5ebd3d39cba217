"""Worst-case load of the CAN bus from the DBC: each frame's length with the most bit stuffing
a classic 11-bit frame can have, times its rate, over the bit rate.

Rates come from the DBC's GenMsgCycleTime, in ms at the 1 kHz loop: 1 is every control period,
10 the slow telemetry (every `telemetry_every` periods), and any other value a period of its
own (HEARTBEAT, 100 ms); 0 or none, a frame sent only when a run starts or ends.
"""

import math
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


# The rates the firmware runs at (a control period of 100 us to 1 s) and the slow telemetry's
# periods it takes: beyond them the load is no bus's, and a rate of 1e308 Hz is no number.
LOOP_HZ_MIN, LOOP_HZ_MAX = 1.0, 10_000.0
TELEMETRY_EVERY_MAX = 65535
BITRATE_MAX = 1_000_000  # classic CAN 2.0


def rows(loop_hz: float = 1000.0, telemetry_every: int = 10) -> list[Row]:
    if not (isinstance(loop_hz, (int, float)) and LOOP_HZ_MIN <= loop_hz <= LOOP_HZ_MAX):
        raise InputError(
            f"the loop rate must lie in [{LOOP_HZ_MIN:g}, {LOOP_HZ_MAX:g}] Hz, got {loop_hz!r}"
        )
    if not (isinstance(telemetry_every, int) and 0 <= telemetry_every <= TELEMETRY_EVERY_MAX):
        raise InputError(
            f"telemetry_every must be a whole number 0..{TELEMETRY_EVERY_MAX}, "
            f"got {telemetry_every!r}"
        )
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
    _check_bitrate(bitrate)
    lines = [f"{'frame':<14}{'bytes':>6}{'bits':>6}{'rate Hz':>10}{'load %':>9}"]
    total = 0.0
    for r in rows(loop_hz, telemetry_every):
        total += r.bits_per_s
        lines.append(
            f"{r.name:<14}{r.length:>6}{r.bits:>6}{r.rate_hz:>10.1f}"
            f"{100 * r.bits_per_s / bitrate:>9.2f}"
        )
    _check_load(total / bitrate)
    lines.append(f"{'total':<14}{'':>6}{'':>6}{'':>10}{100 * total / bitrate:>9.2f}")
    lines.append(
        f"worst case at {bitrate / 1e6:g} Mbit/s, {loop_hz:g} Hz loop, slow telemetry every "
        f"{telemetry_every} steps: {100 * total / bitrate:.1f} % of the bus"
    )
    return "\n".join(lines)


def total_fraction(
    loop_hz: float = 1000.0, telemetry_every: int = 10, bitrate: int = 1_000_000
) -> float:
    _check_bitrate(bitrate)
    return _check_load(sum(r.bits_per_s for r in rows(loop_hz, telemetry_every)) / bitrate)


def _check_bitrate(bitrate) -> None:
    if isinstance(bitrate, bool) or not isinstance(bitrate, int) or not 1 <= bitrate <= BITRATE_MAX:
        raise InputError(f"the bit rate must be a whole number 1..{BITRATE_MAX}, got {bitrate!r}")


def _check_load(fraction: float) -> float:
    """A load that is no finite number is refused, not printed as "inf %"."""
    if not math.isfinite(fraction):
        raise InputError(f"the bus load is not a finite number ({fraction!r})")
    return fraction
