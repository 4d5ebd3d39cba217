"""The same time-optimal timing with toppra, the field's library, as a cross-check of topp.py.

toppra's constraints are linear in (a, x = r^2): A a + B x + c within bounds. The back-EMF and
viscous term C r = C sqrt(x) is not; it is replaced by its tangent at the previous solution's
rate r_p, C (r_p / 2 + x / (2 r_p)), exact there, and the problem solved again until the
duration settles.
"""

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

from omnitrack.design.path_dynamics import PathDynamics
from omnitrack.design.topp import Profile

ITERATIONS = 8
RATE_FLOOR = 0.05  # the tangent's point where the rate is near 0 (its slope is 1 / (2 r))


class _Rows(toppra.constraint.LinearConstraint):
    """|A a + B x + c| <= u_max on every row, with the rate bound as x's."""

    def __init__(self, dyn: PathDynamics, b, c, u_max: float, rate_max: float):
        super().__init__()
        self.dyn, self.b, self.c, self.u_max, self.rate_max = dyn, b, c, u_max, rate_max
        self.identical = True

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        k = self.dyn.A.shape[1]
        F = np.vstack([np.eye(k), -np.eye(k)])
        g = np.full(2 * k, self.u_max)
        xbound = np.tile([0.0, self.rate_max**2], (len(gridpoints), 1))
        return self.dyn.A, self.b, self.c, F, g, None, xbound


def plan(
    dyn: PathDynamics,
    u_max: float,
    rate_max: float = 1.0,
    start_rate: float | None = 0.0,
    end_rate: float | None = 0.0,
    path=None,
) -> Profile:
    """toppra's profile on dyn's grid, the back-EMF term iterated; rest or free (None) ends.
    `path` is any toppra geometric path over the grid (its values are not used: the rows are
    dyn's)."""
    s = dyn.s
    if path is None:
        path = toppra.SplineInterpolator(s, np.stack([s, s], axis=1))
    rate = np.full(len(s), rate_max)  # the first tangent at the cap, each next at the last rates
    profile = None
    for _ in range(ITERATIONS):
        at = np.maximum(rate, RATE_FLOOR)[:, None]
        rows = _Rows(dyn, dyn.B + dyn.C / (2 * at), dyn.C * at / 2 + dyn.D, u_max, rate_max)
        algo = toppra.algorithm.TOPPRA([rows], path, gridpoints=s, solver_wrapper="seidel")
        # toppra takes the end rates as given
        sdd, sd, _ = algo.compute_parameterization(
            0.0 if start_rate is None else start_rate, 0.0 if end_rate is None else end_rate
        )
        if sd is None:
            return Profile(s, rate, np.zeros(len(s)), False)
        rate = np.clip(np.asarray(sd, dtype=float), 0.0, rate_max)
        profile = Profile(s, rate.copy(), np.append(sdd, 0.0), True)
    assert profile is not None
    return profile
