"""The timing of least electrical energy for a given duration, under the same input limit as the
time-optimal one (topp.py).

The clock rate's square is linear between K knots along the path (a constant clock acceleration
between them, so that a start from rest takes a finite time); its slope gives the clock's
acceleration, and path_dynamics the inputs and the supply's power. scipy's
SLSQP minimises the energy the supply delivers without regeneration (its max(P, 0) smoothed
by a softplus of 1 W, so that the gradient exists) subject to the duration and to the input
limit, the latter as the largest |u| of each of K blocks of the grid. SLSQP fits: a few dozen
variables, a smooth objective, one equality and a few dozen inequalities; a convex solver does
not, since neither the energy nor the duration is convex in the rates.
"""

import numpy as np

from omnitrack.design import path_dynamics
from omnitrack.design.topp import Profile, duration_steps

KNOTS = 60
SOFTPLUS_W = 1.0
RATE_FLOOR = 0.02  # an inner knot's least rate: the clock never stops on the way


class Energy:
    """The supply's energy along a timing on `dyn`'s grid, for the model (robot, plant)."""

    def __init__(self, dyn, robot, plant, X, V):
        self.dyn, self.robot, self.plant, self.X, self.V = dyn, robot, plant, X, V

    def inputs(self, rate):
        x = rate**2
        h = np.diff(self.dyn.s)
        accel = np.append(np.diff(x) / (2 * h), 0.0)
        return accel, self.dyn.u(rate, accel)

    def joules(self, rate, smooth: float | None = None) -> tuple[float, float]:
        """(with regeneration, without), or with `smooth` the softplus-smoothed second."""
        _, u = self.inputs(rate)
        power = path_dynamics.power_w(self.robot, self.plant, self.X, self.V, u[:, :3], rate)
        dt = duration_steps(self.dyn.s, rate)
        mid = (power[:-1] + power[1:]) / 2
        regen = float(np.sum(mid.sum(axis=1) * dt))
        if smooth is None:
            return regen, float(np.sum(np.maximum(mid, 0.0).sum(axis=1) * dt))
        soft = smooth * np.logaddexp(0.0, mid / smooth)
        return regen, float(np.sum(soft.sum(axis=1) * dt))


def plan(
    dyn,
    robot,
    plant,
    X,
    V,
    u_max: float,
    duration_s: float,
    start: Profile,
    rate_max: float = 1.0,
    rest: bool = True,
) -> Profile:
    """The least-energy timing of `duration_s` (at least the time-optimal `start`'s), from the
    uniform slowdown of `start` that lasts it."""
    from scipy.optimize import minimize

    s = dyn.s
    knots = np.linspace(s[0], s[-1], KNOTS)
    blocks = np.array_split(np.arange(len(s) - 1), KNOTS)
    energy = Energy(dyn, robot, plant, X, V)

    def rate_of(r):
        return np.sqrt(np.interp(s, knots, r * r))

    def duration(r):
        return float(np.sum(duration_steps(s, rate_of(r))))

    # the time-optimal rates scaled down until the run lasts duration_s
    base = np.interp(knots, s, start.rate)
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = (lo + hi) / 2
        trial = np.maximum(base * mid, RATE_FLOOR)
        if rest:
            trial[0] = trial[-1] = 0.0
        lo, hi = (mid, hi) if duration(trial) > duration_s else (lo, mid)
    r0 = np.maximum(base * hi, RATE_FLOOR)
    bounds = [(RATE_FLOOR, rate_max)] * KNOTS
    if rest:
        r0[0] = r0[-1] = 0.0
        bounds[0] = bounds[-1] = (0.0, 0.0)

    def limit(r):
        _, u = energy.inputs(rate_of(r))
        worst = np.abs(u[:-1]).max(axis=1)
        return u_max - np.array([worst[b].max() for b in blocks])

    result = minimize(
        lambda r: energy.joules(rate_of(r), SOFTPLUS_W)[1],
        r0,
        method="SLSQP",
        bounds=bounds,
        constraints=[
            {"type": "eq", "fun": lambda r: (duration(r) - duration_s) / duration_s},
            {"type": "ineq", "fun": limit},
        ],
        options={"maxiter": 200, "ftol": 1e-9},
    )
    rate = rate_of(result.x)
    accel, _ = energy.inputs(rate)
    # feasible whether or not SLSQP met its tolerance: the limit and the duration are checked
    feasible = (
        bool(np.all(limit(result.x) >= -1e-6))
        and abs(duration(result.x) - duration_s) < 1e-3 * duration_s
    )
    return Profile(s, rate, accel, feasible)
