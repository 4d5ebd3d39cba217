"""The physical range of every robot and plant value the tools take.

A value outside its range is refused when its file is read, naming the key, so that nothing
downstream meets a value it would overflow on (the design's Riccati solution and feasibility
search, the plant's integration, the firmware's fixed point), and nothing the plant would
refuse reaches it: each range lies inside the plant's own limits (hil/plant/src/params.cpp,
checked against the plant by test/hil/test_plant_limits.py). The ranges are far wider than
any robot this tool is for; they are there to keep the arithmetic finite.
"""

import dataclasses
import math

from omnitrack.design import plant_params
from omnitrack.errors import InputError

ANGLE_MAX_RAD = 4 * math.pi  # two turns either way
POSITION_MAX_M = 1000.0  # inside the firmware's Q11.20 positions (|x| < 2048 m)
SPEED_MAX_MPS = 100.0  # of a waypoint's velocity (and rad/s of its angular rate)
INTEGER_MAX = 2_000_000_000  # the plant reads an integer of at most 2e9


@dataclasses.dataclass(frozen=True)
class Range:
    low: float
    high: float
    integer: bool = False
    unit: str = ""

    def text(self) -> str:
        return f"[{self.low:g}, {self.high:g}]" + (f" {self.unit}" if self.unit else "")

    def check(self, where: str, value) -> float:
        """The value as a float (an int for an integer range), or InputError naming `where`."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where}: must be a number, got {value!r}")
        if not math.isfinite(value):
            raise InputError(f"{where}: must be a finite number, got {value!r}")
        if self.integer and value != int(value):
            raise InputError(f"{where}: must be a whole number, got {value!r}")
        # the plant's own conditions first, in its words
        if self.low > 0 and value <= 0:
            raise InputError(f"{where}: must be > 0, got {value!r}")
        if self.low == 0 and value < 0:
            raise InputError(f"{where}: must be >= 0, got {value!r}")
        if not self.low <= value <= self.high:
            raise InputError(f"{where}: must lie in {self.text()}, got {value!r}")
        return int(value) if self.integer else float(value)


# The plant's parameters, by their names in its --set interface (and in plant sets, [sensing],
# --set overrides and a campaign's [vary]); the robot file's keys of the same quantities too.
PLANT = {
    p.name: Range(p.low, p.high, integer=p.integer, unit=p.unit)
    for p in plant_params.PARAMS
    if p.low is not None and p.high is not None
}

# The robot file's values that are no plant parameter.
ROBOT = {
    "width_m": Range(1e-3, 100.0, unit="m"),
    "length_m": Range(1e-3, 100.0, unit="m"),
    "height_m": Range(1e-3, 100.0, unit="m"),
    "max_load_kg": Range(1e-3, 1e5, unit="kg"),
    "gamma": Range(1e-6, 1e6),
    "kp_per_s2": Range(1e-6, 1e6, unit="1/s^2"),
    "kd_per_s": Range(1e-6, 1e6, unit="1/s"),
    "weight": Range(-1e12, 1e12),  # an entry of R or Q
}
WEIGHT_EIG_MIN = 1e-12  # R's least eigenvalue: R^-1 stays finite

POSE = {
    "x": Range(-POSITION_MAX_M, POSITION_MAX_M, unit="m"),
    "y": Range(-POSITION_MAX_M, POSITION_MAX_M, unit="m"),
    "theta": Range(-ANGLE_MAX_RAD, ANGLE_MAX_RAD, unit="rad"),
}


def check_pose(where: str, values) -> tuple:
    """A pose [x, y, theta] within POSE."""
    if not isinstance(values, (list, tuple)) or len(values) != 3:
        raise InputError(f"{where}: must be a list of 3 numbers, got {values!r}")
    return tuple(r.check(f"{where}[{i}]", v) for i, (r, v) in enumerate(zip(POSE.values(), values)))
