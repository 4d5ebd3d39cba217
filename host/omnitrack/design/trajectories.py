"""The paper's desired trajectories in double precision: rose (Eq. 28), astroid (Eq. 30) and
circle (Eq. 31).

Each returns X_d, Xdot_d and Xddot_d as (N, 3) arrays for a vector of times. The rose and the
astroid run along sigma(t), whose rate is never negative, so the rose's heading
atan2(ydot, xdot) equals atan2(y'(sigma), x'(sigma)) and stays defined at t = 0 and t = t0.
"""

import numpy as np

PATHS = ("rose", "astroid", "circle")
CIRCLE_DURATION_S = 60.0  # Section 6: the experiment's 60 s


def sigma(t, t0):
    """sigma(t) of Eq. (28)/(30) with its first two derivatives; held at 2 pi after t0."""
    t = np.clip(np.asarray(t, dtype=float), 0.0, t0)
    k = 4 * np.pi / t0**2
    first = t <= t0 / 2
    s = np.where(first, k * t**2, 2 * np.pi - k * (t - t0) ** 2)
    ds = np.where(first, 2 * k * t, -2 * k * (t - t0))
    dds = np.where(first, 2 * k, -2 * k)
    dds = np.where(t >= t0, 0.0, dds)
    return s, ds, dds


def _chain(f, f1, f2, ds, dds):
    """Position, velocity and acceleration of f(sigma(t)) given f' and f''."""
    return f, f1 * ds, f2 * ds**2 + f1 * dds


def _rose_xy(c, sn, s2):
    """The rose's x and y from cos and sin of sigma and sin of 2 sigma."""
    return 4 * c**2 + 2 * c, 2 * s2 + 2 * sn


def _astroid_xy(c, sn):
    return 4 * c**3, 4 * sn**3


def _circle_phase(t):
    return 0.05 * np.pi * np.asarray(t, dtype=float) - np.pi / 2


def rose(t, t0):
    s, ds, dds = sigma(t, t0)
    c, sn, c2, s2 = np.cos(s), np.sin(s), np.cos(2 * s), np.sin(2 * s)
    px, py = _rose_xy(c, sn, s2)
    x = _chain(px, -4 * s2 - 2 * sn, -8 * c2 - 2 * c, ds, dds)
    y = _chain(py, 4 * c2 + 2 * c, -8 * s2 - 2 * sn, ds, dds)
    # heading: theta = atan2(y', x'), theta_dot = sigma_dot kappa, kappa = (9 + 6 cos)/(5 + 4 cos)
    kappa = (9 + 6 * c) / (5 + 4 * c)
    dkappa = 6 * sn / (5 + 4 * c) ** 2
    th = np.arctan2(4 * c2 + 2 * c, -4 * s2 - 2 * sn)
    th = (th, kappa * ds, dkappa * ds**2 + kappa * dds)
    return _stack(x, y, th)


def astroid(t, t0):
    s, ds, dds = sigma(t, t0)
    c, sn = np.cos(s), np.sin(s)
    px, py = _astroid_xy(c, sn)
    x = _chain(px, -12 * c**2 * sn, 24 * c * sn**2 - 12 * c**3, ds, dds)
    y = _chain(py, 12 * sn**2 * c, 24 * sn * c**2 - 12 * sn**3, ds, dds)
    z = np.zeros_like(s)
    return _stack(x, y, (z + np.pi / 2, z, z))


def circle(t, t0=None):
    """Eq. (31) with the centre of the text, (0, 1), radius 1: it starts at (0, 0)
    (docs/paper-errata.md, 11)."""
    t = np.asarray(t, dtype=float)
    w = 0.05 * np.pi
    a = _circle_phase(t)
    x = (np.cos(a), -w * np.sin(a), -(w**2) * np.cos(a))
    y = (np.sin(a) + 1, w * np.cos(a), -(w**2) * np.sin(a))
    z = np.zeros_like(t)
    return _stack(x, y, (z, z, z))


def _stack(x, y, th):
    return tuple(np.stack([x[i], y[i], th[i]], axis=-1) for i in range(3))


def positions(name, t, t0):
    """(N, 2): the x and y of X_d alone, by evaluate's own expressions, to the bit."""
    if name == "circle":
        a = _circle_phase(t)
        return np.stack([np.cos(a), np.sin(a) + 1], axis=-1)
    s = sigma(t, t0)[0]
    c, sn = np.cos(s), np.sin(s)
    xy = _rose_xy(c, sn, np.sin(2 * s)) if name == "rose" else _astroid_xy(c, sn)
    return np.stack(xy, axis=-1)


def evaluate(name, t, t0):
    return {"rose": rose, "astroid": astroid, "circle": circle}[name](t, t0)
