"""Fixed-point formats for the header's constants (docs/interfaces.md, Fixed point).

Each constant array gets one format: raw = round(value * 2^f) in an int32, with f the
largest number of fractional bits that keeps max|value| * 2^f <= 2^30 (one bit of headroom
for the firmware's sums), limited to 8 <= f <= 46.

The value comes in extended precision (mpmath numbers in a numpy object array), so that the
rounding is that of the exact value, and each array says how close its nearest entry came to
a rounding boundary: an entry near one could round the other way from a value a few ulps off.
"""

import dataclasses
import math

import mpmath
import numpy as np

from omnitrack.errors import InputError

HEADROOM_LIMIT = 2**30
FRAC_MIN, FRAC_MAX = 8, 46
INT32_MAX = 2**31 - 1


@dataclasses.dataclass
class Quantised:
    name: str
    frac: int
    value: np.ndarray  # the real constant
    raw: np.ndarray  # int64 array of the int32 raw values
    boundary_lsb: float  # least distance of an entry's value * 2^f to a half-integer, in LSB

    @property
    def quantised(self) -> np.ndarray:
        return self.raw / 2.0**self.frac

    @property
    def error(self) -> np.ndarray:
        return self.quantised - self.value

    @property
    def headroom_bits(self) -> float:
        """log2 of INT32_MAX over the largest raw magnitude: how far the array is from overflow."""
        peak = np.abs(self.raw).max()
        return math.inf if peak == 0 else math.log2(INT32_MAX / peak)

    @property
    def format(self) -> str:
        return f"Q{31 - self.frac}.{self.frac}"


def choose_frac(peak: float) -> int:
    """Largest f with peak * 2^f <= 2^30, capped at FRAC_MAX; exact for any finite peak."""
    if peak == 0:
        return 30
    mantissa, exponent = math.frexp(peak)  # peak = mantissa * 2^exponent, 0.5 <= mantissa < 1
    return min(FRAC_MAX, 30 - exponent + (1 if mantissa == 0.5 else 0))


def _nearest_and_margin(x, scale):
    """(round(x * scale), distance of x * scale to the nearest half-integer), exactly."""
    scaled = x * scale
    below = mpmath.floor(scaled)
    return int(mpmath.nint(scaled)), float(abs(scaled - below - mpmath.mpf(0.5)))


def quantise(name: str, exact, where: str) -> Quantised:
    """`exact`: an array (numpy, dtype object) of mpmath numbers, or of floats taken as exact."""
    exact = np.asarray(exact, dtype=object)
    value = exact.astype(float)
    peak = float(np.abs(value).max())
    frac = choose_frac(peak)
    if frac < FRAC_MIN:
        raise InputError(
            f"{where}: constant {name} overflows its format: "
            f"max |value| = {peak:.6g} needs fewer than {FRAC_MIN} fractional bits"
        )
    scale = mpmath.mpf(2) ** frac
    with mpmath.workdps(max(mpmath.mp.dps, 50)):
        rounded = [_nearest_and_margin(mpmath.mpf(x), scale) for x in exact.flat]
    raw = np.array([r for r, _ in rounded], dtype=np.int64).reshape(value.shape)
    if np.abs(raw).max() > INT32_MAX:
        raise InputError(f"{where}: constant {name} overflows int32")
    return Quantised(name, frac, value, raw, min(m for _, m in rounded))
