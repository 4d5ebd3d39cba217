"""The wheel inputs along a geometric path as functions of its timing.

A path X(s) is parameterised by its own nominal time s (X' = dX/ds is the nominal velocity).
Driven at the clock rate r = ds/dt with ds/dt's rate a = d^2s/dt^2, the robot's velocity is
X' r and its acceleration X'' r^2 + X' a. Eq. (10) of the true plant, with back-EMF, viscous and
Coulomb friction (feasibility.true_feedforward), is then, for each wheel,

    U(s, r, a) = A(s) a + B(s) r^2 + C(s) r + D(s)

where C is the back-EMF and viscous term and D the rims' Coulomb friction (taken at its
saturated value, sign(rim speed) F_c, for r > 0). The energy the supply delivers follows from
the same model: the armature current is (V_s u - n k_e v_rim / r_w) / R_a.
"""

import dataclasses
from collections.abc import Mapping

import numpy as np

from omnitrack.design import feasibility, model


@dataclasses.dataclass(frozen=True)
class PathDynamics:
    """The coefficients of U on a grid of the path's parameter, for one or more plants: each of
    A, B, C, D has shape (N, K), K = 3 wheels per plant."""

    s: np.ndarray  # (N,) the nominal path time of each grid point
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def u(self, rate: np.ndarray, accel: np.ndarray) -> np.ndarray:
        """U (N, K) along the grid at the clock rates and their rates of change given."""
        r, a = rate[:, None], accel[:, None]
        return self.A * a + self.B * r**2 + self.C * r + self.D * (r > 0)

    def stack(self, other: "PathDynamics") -> "PathDynamics":
        """The constraints of both sets of plants at once (the same grid)."""
        return PathDynamics(
            self.s,
            *(np.hstack([getattr(self, k), getattr(other, k)]) for k in ("A", "B", "C", "D")),
        )


def _polynomial(robot, plant: Mapping, X, V, A, rate: float, accel: float) -> np.ndarray:
    """true_feedforward without Coulomb friction, at one rate and acceleration of the clock."""
    smooth = dict(plant, coulomb_friction_n=(0.0, 0.0, 0.0))
    return feasibility.true_feedforward(robot, smooth, X, V * rate, A * rate**2 + V * accel)


def coefficients(robot, plant: Mapping, s, X, V, A) -> PathDynamics:
    """A, B, C, D (N, 3) of one plant (`plant` overrides the robot file's values, as a run's
    parameters do) at the path's samples X, V = X', A = X'' at nominal times s."""
    plus = _polynomial(robot, plant, X, V, A, 1.0, 0.0)
    minus = _polynomial(robot, plant, X, V, A, -1.0, 0.0)
    a = _polynomial(robot, plant, X, V, A, 0.0, 1.0)
    b, c = (plus + minus) / 2.0, (plus - minus) / 2.0
    coulomb = np.asarray(plant.get("coulomb_friction_n", (0.0, 0.0, 0.0)), dtype=float)
    rims = feasibility.rim_speeds(
        np.asarray(X)[:, 2], feasibility.true_robot(robot, plant).wheel_distance_m, V
    )
    d = model.input_gain(feasibility.true_robot(robot, plant)) * coulomb * np.sign(rims)
    return PathDynamics(np.asarray(s, dtype=float), a, b, c, d)


def power_w(robot, plant: Mapping, X, V, u: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """The electrical power (N, 3) each wheel's bridge draws from the supply, copper losses
    included (negative: regeneration), at inputs u along the path driven at `rate`."""
    true = feasibility.true_robot(robot, plant)
    rims = feasibility.rim_speeds(np.asarray(X)[:, 2], true.wheel_distance_m, V * rate[:, None])
    vs = true.supply_voltage_v
    emf = true.back_emf_v_s_per_rad * true.gear_ratio * rims / true.wheel_radius_m
    current = (vs * u - emf) / true.armature_resistance_ohm
    return vs * u * current
