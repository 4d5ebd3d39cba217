"""Time-optimal timing of a path under the wheels' input limit: a reachability recursion
(TOPP-RA, Pham and Pham 2018) on the exact constraints of path_dynamics, back-EMF included.

On the grid s_0 < ... < s_N (spacing h_i), the state is x_i = r_i^2 (the clock rate squared)
and the control a_i, constant over [s_i, s_i+1], so x_i+1 = x_i + 2 h_i a_i. At each point
every constraint row k must hold:

    |A_k a + B_k x + C_k sqrt(x) + D_k| <= u_max,   0 <= x <= rate_max^2.

For a given x this leaves an interval of a. The backward pass computes, from the end, the
highest x_i from which the end is still reachable (the controllable set's top); the forward
pass then takes the largest a that stays within it. Each top is found by bisection, so the
back-EMF term C sqrt(x) needs no linearisation.
"""

import dataclasses

import numpy as np

from omnitrack.design.path_dynamics import PathDynamics

BISECTIONS = 48
_TINY = 1e-12


@dataclasses.dataclass(frozen=True)
class Profile:
    """A timing: the clock rate r_i at each grid point and its rate a_i over each interval."""

    s: np.ndarray  # (N+1,)
    rate: np.ndarray  # (N+1,)
    accel: np.ndarray  # (N+1,), over the interval from each point; 0 at the last
    feasible: bool

    @property
    def duration_s(self) -> float:
        return float(np.sum(duration_steps(self.s, self.rate)))

    def time(self) -> np.ndarray:
        """The time at each grid point, from 0."""
        return np.concatenate([[0.0], np.cumsum(duration_steps(self.s, self.rate))])


def duration_steps(s: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """The time each interval takes at constant acceleration: 2 h / (r_i + r_i+1)."""
    h = np.diff(s)
    both = rate[:-1] + rate[1:]
    with np.errstate(divide="ignore"):
        return np.where(both > 0, 2.0 * h / np.where(both > 0, both, 1.0), np.inf)


def _bounds(dyn: PathDynamics, i, x, u_max):
    """The interval [lo, hi] of a at grid point(s) i and x = r^2 (arrays broadcast), and
    whether the rows with no a-term hold."""
    a, e = dyn.A[i], dyn.B[i] * x[..., None] + dyn.C[i] * np.sqrt(x)[..., None]
    e = e + dyn.D[i] * (x[..., None] > 0)
    pos, neg = a > _TINY, a < -_TINY
    safe = np.where(pos | neg, a, 1.0)
    up, down = (u_max - e) / safe, (-u_max - e) / safe
    lo = np.where(pos, down, np.where(neg, up, -np.inf)).max(axis=-1)
    hi = np.where(pos, up, np.where(neg, down, np.inf)).min(axis=-1)
    flat = ~(pos | neg)
    ok = np.all(~flat | (np.abs(e) <= u_max), axis=-1)
    return lo, hi, ok


def max_velocity_curve(dyn: PathDynamics, u_max: float, rate_max: float) -> np.ndarray:
    """The highest x_i at which some a is admissible, at every grid point (bisection on the
    feasible set, taken as an interval [0, top])."""
    n = len(dyn.s)
    idx = np.arange(n)
    lo_x, hi_x = np.zeros(n), np.full(n, rate_max**2)
    lo, hi, ok = _bounds(dyn, idx, hi_x, u_max)
    top_ok = ok & (lo <= hi)
    for _ in range(BISECTIONS):
        mid = (lo_x + hi_x) / 2
        lo, hi, ok = _bounds(dyn, idx, mid, u_max)
        good = ok & (lo <= hi)
        lo_x, hi_x = np.where(good, mid, lo_x), np.where(good, hi_x, mid)
    return np.where(top_ok, rate_max**2, lo_x)


def _controllable_top(dyn: PathDynamics, i: int, h: float, target: float, mvc: float, u_max):
    """The highest x <= mvc at grid point i from which the most braking the rows allow lands at
    or below `target` at i + 1. With y = sqrt(x), row k's braking limit makes the landing
    y^2 + 2 h a_min,k(y) a quadratic in y, so each row's condition is an interval of y, found in
    closed form. Returns (top, whether any x is controllable)."""
    a, b, c, d = dyn.A[i], dyn.B[i], dyn.C[i], dyn.D[i]
    rows = np.abs(a) > _TINY
    a, b, c, d = a[rows], b[rows], c[rows], d[rows]
    if not rows.any():
        return mvc, True  # the path is at rest here: the clock's rate moves nothing
    # the braking limit of row k: a >= (-u - e)/a_k for a_k > 0, a >= (u - e)/a_k for a_k < 0
    bound = np.where(a > 0, -u_max, u_max)
    k2 = 1.0 - 2.0 * h * b / a
    k1 = -2.0 * h * c / a
    k0 = 2.0 * h * (bound - d) / a - target
    y_lo, y_hi = 0.0, float(np.sqrt(mvc))
    quad = k2 > _TINY
    if quad.all():  # the rule on a grid fine enough: each row holds between its two roots
        disc = k1 * k1 - 4.0 * k2 * k0
        if np.any(disc < 0):
            return 0.0, False
        root = np.sqrt(disc)
        y_lo = max(y_lo, float(np.max((-k1 - root) / (2 * k2))))
        y_hi = min(y_hi, float(np.min((-k1 + root) / (2 * k2))))
    else:
        for q2, q1, q0 in zip(k2, k1, k0, strict=True):
            y_lo, y_hi = _row_interval(q2, q1, q0, y_lo, y_hi)
    if y_lo > y_hi + _TINY:
        return 0.0, False
    return min(mvc, y_hi * y_hi), True


def _row_interval(q2, q1, q0, y_lo, y_hi):
    """[y_lo, y_hi] narrowed to where q2 y^2 + q1 y + q0 <= 0 (an empty one: y_lo > y_hi)."""
    if abs(q2) < _TINY:
        if abs(q1) < _TINY:
            return (y_lo, y_hi) if q0 <= _TINY else (1.0, 0.0)
        root = -q0 / q1
        return (y_lo, min(y_hi, root)) if q1 > 0 else (max(y_lo, root), y_hi)
    disc = q1 * q1 - 4.0 * q2 * q0
    if q2 > 0:
        if disc < 0:
            return 1.0, 0.0
        r = np.sqrt(disc)
        return max(y_lo, (-q1 - r) / (2 * q2)), min(y_hi, (-q1 + r) / (2 * q2))
    if disc <= 0:
        return y_lo, y_hi  # q2 < 0 and no roots: it holds everywhere
    r = np.sqrt(disc)
    lo, hi = sorted(((-q1 - r) / (2 * q2), (-q1 + r) / (2 * q2)))
    # it holds outside (lo, hi): keep the part of [y_lo, y_hi] above hi, or else below lo
    return (max(y_lo, hi), y_hi) if y_hi >= hi else (y_lo, min(y_hi, lo))


def plan(
    dyn: PathDynamics,
    u_max: float,
    rate_max: float = 1.0,
    start_rate: float | None = 0.0,
    end_rate: float | None = 0.0,
) -> Profile:
    """The time-optimal profile: rest (rate 0) or free (None) at each end."""
    s = dyn.s
    n = len(s)
    h = np.diff(s)
    mvc = max_velocity_curve(dyn, u_max, rate_max)
    top = np.empty(n)
    top[-1] = mvc[-1] if end_rate is None else min(end_rate**2, mvc[-1])
    feasible = True
    for i in range(n - 2, -1, -1):
        top[i], ok = _controllable_top(dyn, i, h[i], top[i + 1], mvc[i], u_max)
        feasible &= ok
    x = np.empty(n)
    x[0] = top[0] if start_rate is None else min(start_rate**2, top[0])
    acc = np.zeros(n)
    for i in range(n - 1):
        lo, hi, ok = _bounds(dyn, i, np.asarray(x[i]), u_max)
        nxt = min(top[i + 1], x[i] + 2 * h[i] * hi) if ok and lo <= hi else top[i + 1]
        nxt = max(nxt, 0.0)
        acc[i] = (nxt - x[i]) / (2 * h[i])
        x[i + 1] = nxt
    acc[-1] = 0.0  # no interval follows the last point
    return Profile(s, np.sqrt(x), acc, feasible)
