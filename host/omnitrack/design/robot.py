"""Robot description files: load a TOML file of the paper's Tables 1-4 and validate every key,
each value within its physical range (omnitrack.design.ranges)."""

import dataclasses
import hashlib
import math
import tomllib

import numpy as np

from omnitrack import input_files
from omnitrack.design import plant_params, ranges
from omnitrack.errors import InputError

# (section, key, attribute, check) for every scalar; check names the condition a value must meet,
# on top of the attribute's range.
POSITIVE, NON_NEGATIVE, ANY, POSITIVE_INT = "> 0", ">= 0", "finite", "a positive integer"
GAMMA_DEFAULT = 1.0  # erratum 5: the paper never gives gamma
# [controller] design: the paper's Eq. (22)-(23), or the textbook H-infinity state feedback
# (omnitrack.design.hinf), whose gamma is the optimum it computes, not a key of the file.
DESIGNS = ("paper", "hinf")
DESIGN_DEFAULT = "paper"
_CHECKS = {
    "positive": POSITIVE,
    "non_negative": NON_NEGATIVE,
    "any": ANY,
    "positive_integer": POSITIVE_INT,
}
# the plant's parameters a robot file gives (hil/msg/run.toml), then the robot's own values
_SCALARS = [
    (p.robot_key[0], p.robot_key[1], p.name, _CHECKS[p.robot_check])
    for p in plant_params.PARAMS
    if p.robot_key is not None
] + [
    ("robot", "width_m", "width_m", POSITIVE),
    ("robot", "length_m", "length_m", POSITIVE),
    ("robot", "height_m", "height_m", POSITIVE),
    ("robot", "max_load_kg", "max_load_kg", POSITIVE),
]
# Keys that are not scalars of _SCALARS.
_OTHER_KEYS = {
    "robot": {"name"},
    "controller": {"kp_per_s2", "kd_per_s", "r_weight", "q_weight", "gamma", "design"},
}
# Tables that moved out of the robot file, and where they went.
_MOVED = {
    "hardware": "the PWM period is the board's (firmware/boards/<board>/board.toml) and the "
    "encoder's counts per revolution are [encoder] counts_per_rev",
}


@dataclasses.dataclass(frozen=True)
class Robot:
    """A validated robot description. Matrices are numpy arrays; units are in the names."""

    path: str
    sha256: str
    name: str
    mass_kg: float
    inertia_kgm2: float
    wheel_distance_m: float
    width_m: float
    length_m: float
    height_m: float
    max_load_kg: float
    load_mass_kg: float
    load_offset_m: float
    load_angle_rad: float
    armature_resistance_ohm: float
    back_emf_v_s_per_rad: float
    torque_constant_nm_per_a: float
    gear_ratio: float
    wheel_inertia_kgm2: float
    viscous_friction_nm_s_per_rad: float
    supply_voltage_v: float
    wheel_radius_m: float
    gamma: float
    control_period_s: float
    encoder_counts_per_rev: int
    kp: np.ndarray  # diag of K_P, s^-2
    kd: np.ndarray  # diag of K_D, s^-1
    R: np.ndarray  # 3x3 weight of U_H
    Q: np.ndarray  # 6x6 weight of chi
    design: str = DESIGN_DEFAULT  # one of DESIGNS

    def replace(self, **changes) -> "Robot":
        return dataclasses.replace(self, **changes)


def _fail(path, key, condition):
    raise InputError(f"{path}: {key}: {condition}")


def _refuse_unknown(data: dict, path: str) -> None:
    """A key the tool does not read is a typo or a stale file: refused, not silently ignored."""
    known: dict[str, set] = {}
    for section, key, _, _ in _SCALARS:
        known.setdefault(section, set()).add(key)
    for section, keys in _OTHER_KEYS.items():
        known.setdefault(section, set()).update(keys)
    for section, table in data.items():
        if section in _MOVED:
            _fail(path, section, f"no longer in the robot file: {_MOVED[section]}")
        if section not in known:
            _fail(path, section, "unknown table")
        if isinstance(table, dict):
            for key in table:
                if key not in known[section]:
                    _fail(path, f"{section}.{key}", "unknown key")


def _lookup(data, path, section, key):
    table = data.get(section)
    if not isinstance(table, dict):
        _fail(path, section, "missing table" if table is None else "must be a table")
    if key not in table:
        _fail(path, f"{section}.{key}", "missing key")
    return table[key]


def _range(attr: str) -> ranges.Range:
    return ranges.PLANT.get(attr) or ranges.ROBOT[attr]


def _number(path, key, value, check, attr=None):
    """A value meeting `check` and, for an attribute with one, within its physical range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(path, key, f"must be a number, got {type(value).__name__}")
    if not math.isfinite(value):
        _fail(path, key, "must be finite")
    if check == POSITIVE and not value > 0:
        _fail(path, key, f"must be > 0, got {value}")
    if check == NON_NEGATIVE and not value >= 0:
        _fail(path, key, f"must be >= 0, got {value}")
    if check == POSITIVE_INT and (not isinstance(value, int) or value <= 0):
        _fail(path, key, f"must be a positive integer, got {value!r}")
    if attr is not None:
        _range(attr).check(f"{path}: {key}", value)
    return value


def _matrix(path, key, value, n):
    """A weight given as a list of n numbers (its diagonal) or as an n x n nested list."""
    if not isinstance(value, list) or len(value) != n:
        _fail(path, key, f"must be a list of {n} numbers or an {n}x{n} matrix")
    if all(isinstance(row, list) for row in value):
        if any(len(row) != n for row in value):
            _fail(path, key, f"must be an {n}x{n} matrix")
        rows = [[_number(path, key, v, ANY, "weight") for v in row] for row in value]
        return np.array(rows, dtype=float)
    return np.diag([_number(path, key, v, ANY, "weight") for v in value]).astype(float)


def _vector(path, key, value, n):
    if not isinstance(value, list) or len(value) != n:
        _fail(path, key, f"must be a list of {n} numbers")
    attr = key.split(".")[-1]
    return np.array([_number(path, key, v, POSITIVE, attr) for v in value], dtype=float)


def _is_spd(m):
    return np.allclose(m, m.T, rtol=0, atol=1e-12 * max(1.0, np.abs(m).max())) and (
        np.linalg.eigvalsh((m + m.T) / 2).min() > 0
    )


def _design(path, controller) -> str:
    if not isinstance(controller, dict):
        return DESIGN_DEFAULT  # the table's absence is reported with its first required key
    design = controller.get("design", DESIGN_DEFAULT)
    if design not in DESIGNS:
        names = " or ".join(f'"{d}"' for d in DESIGNS)
        _fail(path, "controller.design", f"must be {names}, got {design!r}")
    if design == "hinf" and "gamma" in controller:
        _fail(path, "controller.gamma", 'not read by design = "hinf": its gamma is the optimum')
    return design


def parse_robot(text: bytes, path: str) -> Robot:
    """Validates a robot file's bytes; every failure names the file, the key and the condition."""
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except ValueError as exc:
        # an integer past Python's digit limit for int()
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        # tomllib parses nested arrays and tables by recursion
        raise InputError(f"{path}: not valid TOML: nested too deep") from None
    _refuse_unknown(data, path)
    fields = {}
    for section, key, attr, check in _SCALARS:
        value = _lookup(data, path, section, key)
        fields[attr] = _number(path, f"{section}.{key}", value, check, attr)
    controller = data.get("controller")
    design = _design(path, controller)
    gamma = (
        controller.get("gamma", GAMMA_DEFAULT) if isinstance(controller, dict) else GAMMA_DEFAULT
    )
    fields["gamma"] = _number(path, "controller.gamma", gamma, POSITIVE, "gamma")
    name = _lookup(data, path, "robot", "name")
    if not isinstance(name, str) or not name.isidentifier():
        _fail(path, "robot.name", "must be a C identifier string")
    kp = _vector(path, "controller.kp_per_s2", _lookup(data, path, "controller", "kp_per_s2"), 3)
    kd = _vector(path, "controller.kd_per_s", _lookup(data, path, "controller", "kd_per_s"), 3)
    R = _matrix(path, "controller.r_weight", _lookup(data, path, "controller", "r_weight"), 3)
    Q = _matrix(path, "controller.q_weight", _lookup(data, path, "controller", "q_weight"), 6)
    if not _is_spd(R):
        _fail(path, "controller.r_weight", "R must be symmetric positive definite")
    if np.linalg.eigvalsh(R).min() < ranges.WEIGHT_EIG_MIN:
        _fail(
            path,
            "controller.r_weight",
            f"R's least eigenvalue must be at least {ranges.WEIGHT_EIG_MIN:g} (R^-1 stays finite)",
        )
    if not np.allclose(Q, Q.T):
        _fail(path, "controller.q_weight", "Q must be symmetric")
    if np.linalg.eigvalsh(Q - np.eye(6)).min() <= 0:
        _fail(path, "controller.q_weight", "Q - I must be positive definite (Eq. 24)")
    # The firmware's own limits (firmware/core/ot_odometry.c, ot_gains.h): a period of whole
    # microseconds from 100 us to 1 s; the counter resolution's range keeps it below 2^31.
    period_us = fields["control_period_s"] * 1e6
    if not (100 <= period_us <= 1_000_000 and abs(period_us - round(period_us)) < 1e-6):
        _fail(
            path,
            "timing.control_period_s",
            "must be whole microseconds from 100 us to 1 s "
            f"(the firmware's range), got {fields['control_period_s']!r}",
        )
    gamma = fields["gamma"]
    if (
        design == "paper"
        and np.linalg.eigvalsh(2 * np.linalg.inv(R) - gamma**2 * np.eye(3)).min() <= 0
    ):
        limit = math.sqrt(2 / np.linalg.eigvalsh(R).max())
        _fail(
            path,
            "controller.gamma",
            f"gamma = {gamma} too large: 2 R^-1 - gamma^2 I must be positive definite "
            f"(gamma < {limit:.6g})",
        )
    return Robot(
        path=path,
        sha256=hashlib.sha256(text).hexdigest(),
        name=name,
        kp=kp,
        kd=kd,
        R=R,
        Q=Q,
        design=design,
        **fields,
    )


def load_robot(path) -> Robot:
    path = str(path)
    return parse_robot(input_files.read_bytes(path, "robot file"), path)
