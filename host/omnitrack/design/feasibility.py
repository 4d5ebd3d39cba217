"""Feasibility of a path: the peak |u| that its nominal feedforward needs
(docs/paper-errata.md, erratum 18).

Along a perfectly tracked path, Eq. (14) reduces to U = M~1(theta_d) Xdd_d + M~2(theta_d,
thetadot_d) Xdot_d. Where that exceeds 1, no controller can follow the path on the 12 V supply.
On the true plant of a run (true_feedforward) the same holds with its own parameters, and with
what the nominal model leaves out: the Coulomb friction at the rims and, where the plant models
it, the wheels' inertia.
"""

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import scipy  # its submodules load on first use: the CLI starts without them

from omnitrack.design import model, trajectories
from omnitrack.design.robot import Robot

# The plant's parameters that are the robot file's own (the rest are the plant's alone).
ROBOT_FIELDS = {f.name for f in dataclasses.fields(Robot)}
_COULOMB_SMOOTHING_MPS = 1e-3  # the plant's default (hil/plant/include/plant/params.hpp)

SAMPLES = 30001
U_MAX_FEASIBLE = 0.8  # the margin below full duty that the feasible scenarios keep
T0_RESOLUTION_S = 0.1
T0_SEARCH_LIMIT_S = 1e6
T0_MIN_S = 1.0  # the firmware's least t0 (ot_traj_init)


def _rotate_back(theta, vec):
    """Rz(-theta) applied row-wise to (N, 3) vectors."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack(
        [c * vec[:, 0] + s * vec[:, 1], -s * vec[:, 0] + c * vec[:, 1], vec[:, 2]], axis=1
    )


def feedforward(robot, X, V, A) -> np.ndarray:
    """U_ff for (N, 3) desired pose, velocity and acceleration, via the exact split of M~1, M~2."""
    split = model.nominal_split(robot)
    th = X[:, 2]
    return (
        _rotate_back(th, A) @ split["M1"].T
        + _rotate_back(th, V) @ split["M2V"].T
        + np.outer(V[:, 2] ** 2, split["M2W"])
    )


def rim_speeds(theta, l, vel):
    """K_C^T(theta) Xdot of Eq. (1), row-wise: the wheels' rim speeds (N, 3)."""
    out = np.empty_like(vel)
    for i, phase in enumerate((math.pi / 3, 0.0, -math.pi / 3)):
        sign = -1.0 if i != 1 else 1.0
        s, c = np.sin(theta + phase), np.cos(theta + phase)
        out[:, i] = sign * s * vel[:, 0] - sign * c * vel[:, 1] + l * vel[:, 2]
    return out


def _rim_rates(theta, l, vel, acc):
    """d/dt of the rim speeds: K_C^T(theta) Xdd + thetadot dK_C^T/dtheta Xdot."""
    out = rim_speeds(theta, l, acc)
    for i, phase in enumerate((math.pi / 3, 0.0, -math.pi / 3)):
        sign = -1.0 if i != 1 else 1.0
        s, c = np.sin(theta + phase), np.cos(theta + phase)
        out[:, i] += vel[:, 2] * (sign * c * vel[:, 0] + sign * s * vel[:, 1])
    return out


def true_robot(robot, plant: Mapping):
    """The robot file's values overridden by those of `plant` that a robot file holds."""
    own = {k: float(v) for k, v in plant.items() if k in ROBOT_FIELDS}
    own.pop("encoder_counts_per_rev", None)  # an integer, and no part of the dynamics
    return robot.replace(**own)


def true_feedforward(robot, plant: Mapping, X, V, A) -> np.ndarray:
    """U (N, 3) that drives the true plant along (X, V, A): the robot file's values overridden by
    `plant` (the plant's parameters by name, as a run sets them), with the rims' Coulomb
    friction F_c tanh(v / smoothing) and, where include_wheel_inertia is set, the wheels'
    inertia J vdot / r^2 added as the wheel forces they take (u = input gain times force)."""
    true = true_robot(robot, plant)
    X, V, A = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (X, V, A))
    u = feedforward(true, X, V, A)
    gain = model.input_gain(true)
    theta, l = X[:, 2], true.wheel_distance_m
    coulomb = np.asarray(plant.get("coulomb_friction_n", (0.0, 0.0, 0.0)), dtype=float)
    smoothing = float(plant.get("coulomb_smoothing_mps", _COULOMB_SMOOTHING_MPS))
    if np.any(coulomb != 0.0):
        u = u + gain * coulomb * np.tanh(rim_speeds(theta, l, V) / smoothing)
    if plant.get("include_wheel_inertia"):
        jr2 = true.wheel_inertia_kgm2 / true.wheel_radius_m**2
        u = u + gain * jr2 * _rim_rates(theta, l, V, A)
    return u


def peak_u(robot, path: str, t0: float) -> float:
    duration = trajectories.CIRCLE_DURATION_S if path == "circle" else t0
    t = np.linspace(0.0, duration, SAMPLES)
    return float(np.abs(feedforward(robot, *trajectories.evaluate(path, t, t0))).max())


def shortest_t0(robot, path: str, u_max: float = U_MAX_FEASIBLE) -> float | None:
    """Smallest t0 of at least 1 s, rounded up to 0.1 s, whose feedforward keeps |u_i| <= u_max
    (None: beyond 1e6 s)."""
    if path == "circle":
        raise ValueError("the circle of Eq. (31) has no t0")
    f = lambda t0: peak_u(robot, path, t0) - u_max  # noqa: E731
    if f(T0_MIN_S) <= 0:
        return T0_MIN_S  # a strong drive: the shortest t0 the firmware takes is feasible
    hi = 150.0
    while f(hi) > 0:
        hi *= 2
        if hi > T0_SEARCH_LIMIT_S:
            return None
    lo = hi / 2
    while f(lo) <= 0 and lo > T0_MIN_S:
        lo /= 2
    lo = max(lo, T0_MIN_S)  # f(lo) > 0 >= f(hi): brentq has its change of sign
    t0 = scipy.optimize.brentq(f, lo, hi, xtol=1e-3)
    t0 = np.ceil(t0 / T0_RESOLUTION_S) * T0_RESOLUTION_S
    while f(t0) > 0:
        t0 += T0_RESOLUTION_S
    return round(float(t0), 1)


def report(robot, t0_paper: float = 150.0) -> dict:
    return {
        "peak_abs_u": {
            "rose_t0_150s": peak_u(robot, "rose", t0_paper),
            "astroid_t0_150s": peak_u(robot, "astroid", t0_paper),
            "circle_eq31": peak_u(robot, "circle", 0.0),
        },
        "u_max_feasible": U_MAX_FEASIBLE,
        "shortest_t0_s": {
            "rose": shortest_t0(robot, "rose"),
            "astroid": shortest_t0(robot, "astroid"),
        },
    }


@dataclasses.dataclass(frozen=True)
class Need:
    """The peak |u_i| a path's feedforward needs on a plant, and where."""

    peak_abs_u: float
    at_s: float  # the path time of the peak
    wheel: int  # the wheel that needs it (0..2)


def true_need(robot, plant: Mapping, X, V, A, t) -> Need:
    """The peak of true_feedforward over the samples (X, V, A) at the times t."""
    u = np.abs(true_feedforward(robot, plant, X, V, A))
    k, wheel = np.unravel_index(int(np.argmax(u)), u.shape)
    return Need(float(u[k, wheel]), float(np.asarray(t)[k]), int(wheel))
