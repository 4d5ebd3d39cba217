"""Feasibility of a path: the peak |u| that its nominal feedforward needs
(docs/paper-errata.md, erratum 18).

Along a perfectly tracked path, Eq. (14) reduces to U = M~1(theta_d) Xdd_d + M~2(theta_d,
thetadot_d) Xdot_d. Where that exceeds 1, no controller can follow the path on the 12 V supply.
"""

import numpy as np
import scipy.optimize

from omnitrack.design import model, trajectories

SAMPLES = 30001
U_MAX_FEASIBLE = 0.8  # the margin below full duty that the feasible scenarios keep
T0_RESOLUTION_S = 0.1
T0_SEARCH_LIMIT_S = 1e6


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


def peak_u(robot, path: str, t0: float) -> float:
    duration = trajectories.CIRCLE_DURATION_S if path == "circle" else t0
    t = np.linspace(0.0, duration, SAMPLES)
    return float(np.abs(feedforward(robot, *trajectories.evaluate(path, t, t0))).max())


def shortest_t0(robot, path: str, u_max: float = U_MAX_FEASIBLE) -> float | None:
    """Smallest t0, rounded up to 0.1 s, whose feedforward keeps |u_i| <= u_max (None: beyond
    1e6 s)."""
    if path == "circle":
        raise ValueError("the circle of Eq. (31) has no t0")
    f = lambda t0: peak_u(robot, path, t0) - u_max  # noqa: E731
    hi = 150.0
    while f(hi) > 0:
        hi *= 2
        if hi > T0_SEARCH_LIMIT_S:
            return None
    lo = hi / 2
    while f(lo) <= 0 and lo > 1.0:
        lo /= 2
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
