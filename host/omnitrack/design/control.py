"""The control law of Eq. (14) and (22) in double precision, the reference for the firmware.

Stable sign convention (erratum 1): U = M~1(Xdd_d + K_D e_dot + K_P e) + M~2 Xdot + U_H,
U_H = M~1 K_H chi with K_H = -R^-1 B1^T P, e = X_d - X and e_theta wrapped to [-pi, pi).
"""

import math

import numpy as np

from omnitrack.design import model


def wrap_angle(a: float) -> float:
    """Wraps an angle to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def wrap_angles(a: np.ndarray) -> np.ndarray:
    """wrap_angle of every element (np.remainder is Python's % for floats)."""
    return np.remainder(a + math.pi, 2 * math.pi) - math.pi


def reference_u(robot, x, v, xd, vd, ad, robust, k_h=None):
    """Returns (U, U_H) for state (x, v), desired (xd, vd, ad); robust toggles U_H.

    k_h defaults to the gain synthesised from the robot file.
    """
    x, v, xd, vd, ad = (np.asarray(a, dtype=float) for a in (x, v, xd, vd, ad))
    if k_h is None:
        from omnitrack.design.synthesis import synthesise

        k_h = synthesise(robot).K_H
    e = xd - x
    e[2] = wrap_angle(e[2])
    e_dot = vd - v
    m1 = model.m1(robot, x[2])
    u_h = m1 @ (k_h @ np.concatenate([e, e_dot])) if robust else np.zeros(3)
    u = m1 @ (ad + robot.kd * e_dot + robot.kp * e) + model.m2(robot, x[2], v[2]) @ v + u_h
    return u, u_h
