"""Waypoint paths: quintic segments through given poses and velocities (zero acceleration at
each waypoint), built with scipy's BPoly.from_derivatives. Between two waypoints on one line
with velocities along it the segment stays on that line, which is how a path crosses a door.

A waypoint is [t, x, y, theta, xdot, ydot, thetadot] (s, m, rad, m/s, rad/s).
"""

import dataclasses

import numpy as np
import scipy  # its submodules load on first use: the CLI starts without them

from omnitrack.errors import InputError

COEFFS = 6  # quintic: the coefficients per axis of a segment


@dataclasses.dataclass
class Segment:
    duration_s: float
    coeff: np.ndarray  # (3, 6): p_k(u) = sum_j coeff[k, j] u^j, u = tau / duration in [0, 1]


@dataclasses.dataclass
class WaypointPath:
    times: np.ndarray
    poly: list  # one scipy BPoly per axis (x, y, theta)
    segments: list

    def evaluate(self, t):
        """X_d, Xdot_d, Xddot_d as (N, 3) arrays; the path rests at its ends outside its span."""
        t = np.clip(np.asarray(t, dtype=float), self.times[0], self.times[-1])
        x = np.stack([p(t) for p in self.poly], axis=-1)
        v = np.stack([p.derivative(1)(t) for p in self.poly], axis=-1)
        a = np.stack([p.derivative(2)(t) for p in self.poly], axis=-1)
        return x, v, a


def build(waypoints) -> WaypointPath:
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 2 or w.shape[1] != 7 or len(w) < 2:
        raise InputError(
            "a waypoint path needs at least two [t, x, y, theta, xdot, ydot, thetadot] rows"
        )
    times = w[:, 0]
    if times[0] != 0.0 or np.any(np.diff(times) <= 0):
        raise InputError("waypoint times must start at 0 and increase")
    poly = [
        scipy.interpolate.BPoly.from_derivatives(
            times, [[w[i, 1 + k], w[i, 4 + k], 0.0] for i in range(len(w))]
        )
        for k in range(3)
    ]
    segments = []
    for i in range(len(w) - 1):
        duration = times[i + 1] - times[i]
        coeff = np.zeros((3, COEFFS))
        for k in range(3):
            # Power basis in tau = t - t_i, then in u = tau / duration: c_j duration^j.
            pp = scipy.interpolate.PPoly.from_bernstein_basis(poly[k])
            c = pp.c[::-1, i]  # ascending powers of tau
            coeff[k, : len(c)] = c * duration ** np.arange(len(c))
        segments.append(Segment(duration, coeff))
    return WaypointPath(times, poly, segments)
