"""The core's trajectories (omnitrack-fw-traj) against derivatives of Eq. (28), (30) and (31) taken
symbolically with sympy, and the waypoint path against numpy's polynomial derivatives."""

import subprocess

import numpy as np
import pytest
import sympy as sp

from fw_testlib import Q20, parse_csv, tool

# Tolerances in LSBs of Q11.20: positions come from Q1.30 sines rounded once; rates and
# accelerations carry the rounding of sigma_dot, sigma_ddot and the products.
TOL_POS = 3 * Q20
TOL_VEL = 10 * Q20
TOL_ACC = 24 * Q20
TOL_TH = 4e-8


def sample(kind, t0, start, t_from, t_to, step, path=None):
    cmd = [
        str(tool("omnitrack-fw-traj")),
        "--traj",
        kind,
        "--t0",
        str(float(t0)),
        "--start",
        str(float(start)),
        "--from",
        str(float(t_from)),
        "--to",
        str(float(t_to)),
        "--step",
        str(float(step)),
    ]
    if path is not None:
        cmd += ["--path", str(path)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    names, data = parse_csv(res.stdout)
    assert names == ["t", "xd", "yd", "thd", "vxd", "vyd", "wd", "axd", "ayd", "alphad"]
    return data


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def symbolic(kind, t0):
    """Position, velocity and acceleration functions of tau for each half of sigma(t)."""
    tau = sp.symbols("tau", real=True)
    k = 4 * sp.pi / sp.Float(t0) ** 2
    halves = [k * tau**2, 2 * sp.pi - k * (tau - sp.Float(t0)) ** 2]
    funcs = []
    for sigma in halves:
        s = sp.symbols("s", real=True)
        if kind == "rose":
            xs = 4 * sp.cos(s) ** 2 + 2 * sp.cos(s)
            ys = 4 * sp.cos(s) * sp.sin(s) + 2 * sp.sin(s)
            ths = sp.atan2(sp.diff(ys, s), sp.diff(xs, s))  # theta_d = atan2(y'(sigma), x'(sigma))
        else:
            xs = 4 * sp.cos(s) ** 3
            ys = 4 * sp.sin(s) ** 3
            ths = sp.pi / 2 + 0 * s
        exprs = [e.subs(s, sigma) for e in (xs, ys, ths)]
        pos = [sp.lambdify(tau, e, "numpy") for e in exprs]
        vel = [sp.lambdify(tau, sp.diff(e, tau), "numpy") for e in exprs]
        acc = [sp.lambdify(tau, sp.diff(e, tau, 2), "numpy") for e in exprs]
        funcs.append((pos, vel, acc))
    return funcs


def evaluate_symbolic(funcs, tau, t0):
    out = np.zeros((len(tau), 9))
    first = tau <= t0 / 2
    for half, mask in ((0, first), (1, ~first)):
        pos, vel, acc = funcs[half]
        for i in range(3):
            out[mask, i] = np.broadcast_to(pos[i](tau[mask]), mask.sum())
            out[mask, 3 + i] = np.broadcast_to(vel[i](tau[mask]), mask.sum())
            out[mask, 6 + i] = np.broadcast_to(acc[i](tau[mask]), mask.sum())
    return out


def compare(data, ref, label, tol_th=TOL_TH, rel=0.0):
    """Max errors against the reference; rel adds a tolerance proportional to |rate| (the
    rounding of a Q11.20 rate constant is relative)."""
    err_pos = np.abs(data[:, 1:3] - ref[:, 0:2]).max()
    err_th = np.abs(wrap(data[:, 3] - ref[:, 2])).max()
    err_vel = np.abs(data[:, 4:7] - ref[:, 3:6]) - rel * np.abs(ref[:, 3:6])
    err_acc = np.abs(data[:, 7:10] - ref[:, 6:9]) - rel * np.abs(ref[:, 6:9])
    print(
        f"\n{label}: max error pos {err_pos:.2e} m, theta {err_th:.2e} rad, "
        f"vel {err_vel.max():.2e}, acc {err_acc.max():.2e}"
        + (f" (beyond {rel:g} |ref|)" if rel else "")
    )
    assert err_pos <= TOL_POS
    assert err_th <= tol_th
    assert err_vel.max() <= TOL_VEL
    assert err_acc.max() <= TOL_ACC


@pytest.mark.parametrize("kind", ["rose", "astroid"])
@pytest.mark.parametrize("t0, start", [(150.0, 0.0), (37.5, 2.25)])
def test_sigma_paths_match_symbolic_derivatives(kind, t0, start):
    step = t0 / 20000
    data = sample(kind, t0, start, start, start + t0, step)
    tau = data[:, 0] - start
    assert abs(tau[0]) < 1e-9 and abs(tau[-1] - t0) < 1e-6  # the whole path, both ends included
    ref = evaluate_symbolic(symbolic(kind, t0), tau, t0)
    compare(data, ref, f"{kind} t0={t0}")
    # The path really moves and turns: a constant output would not be a test.
    assert np.ptp(data[:, 1]) > 3 and np.abs(data[:, 4:6]).max() > 0.1 * 150 / t0
    if kind == "rose":
        assert np.abs(data[:, 6]).max() > 0.1 * 150 / t0


@pytest.mark.parametrize("kind", ["rose", "astroid"])
def test_rests_outside_the_run(kind):
    t0, start = 40.0, 5.0
    before = sample(kind, t0, start, 0.0, 4.9, 0.7)
    after = sample(kind, t0, start, 45.1, 60.0, 1.3)
    ends = sample(kind, t0, start, start, start + t0, t0)
    for rows, end in ((before, ends[0]), (after, ends[-1])):
        np.testing.assert_allclose(rows[:, 1:4], np.tile(end[1:4], (len(rows), 1)), atol=TOL_POS)
        np.testing.assert_array_equal(rows[:, 4:10], 0.0)


def test_circle_matches_symbolic_derivatives():
    t0 = 40.0  # Eq. (31): 0.05 pi rad/s
    tau = sp.symbols("tau", real=True)
    phase = 2 * sp.pi / t0 * tau - sp.pi / 2
    exprs = [sp.cos(phase), sp.sin(phase) + 1, sp.Integer(0)]  # centre (0, 1): errata 11
    data = sample("circle", t0, 1.0, 1.0, 1.0 + 2.5 * t0, 0.005)
    tt = data[:, 0] - 1.0
    ref = np.zeros((len(tt), 9))
    for i, e in enumerate(exprs):
        for order in range(3):
            f = sp.lambdify(tau, sp.diff(e, tau, order), "numpy")
            ref[:, 3 * order + i] = np.broadcast_to(f(tt), tt.shape)
    compare(data, ref, "circle")
    np.testing.assert_allclose(
        data[0, 1:3], [0.0, 0.0], atol=TOL_POS
    )  # starts at the robot's start


def test_waypoint_path_matches_polynomial_derivatives(tmp_path):
    rng = np.random.default_rng(5)
    durations = np.array([2.0, 0.75, 5.0, 1.25, 3.0])
    coeff = np.round(rng.uniform(-3, 3, (len(durations), 3, 6)) * 2**20) / 2**20
    coeff[:, 2, 0] += 9.0  # headings beyond pi exercise the wrap
    rows = [np.concatenate([[d], c.ravel()]) for d, c in zip(durations, coeff)]
    header = "duration_s," + ",".join(f"{a}{j}" for a in ("x", "y", "th") for j in range(6))
    seg_file = tmp_path / "segments.csv"
    np.savetxt(seg_file, np.array(rows), delimiter=",", header=header, comments="", fmt="%.17g")
    start = 0.5
    data = sample("path", 1.0, start, 0.0, start + durations.sum() + 1.0, 0.001, seg_file)
    t = data[:, 0] - start
    begins = np.concatenate([[0.0], np.cumsum(durations)])
    ref = np.zeros((len(t), 9))
    for n, row in enumerate(t):
        if row < 0:
            k, u, moving = 0, 0.0, False
        elif row >= begins[-1]:
            k, u, moving = len(durations) - 1, 1.0, False
        else:
            k = int(np.searchsorted(begins, row, side="right") - 1)
            u, moving = (row - begins[k]) / durations[k], True
        for i in range(3):
            p = np.polynomial.Polynomial(coeff[k, i])
            ref[n, i] = p(u)
            if moving:
                ref[n, 3 + i] = p.deriv(1)(u) / durations[k]
                ref[n, 6 + i] = p.deriv(2)(u) / durations[k] ** 2
    ref[:, 2] = wrap(ref[:, 2])
    # Segment joins are discontinuous here, so skip samples within one LSB of time of a join.
    near_join = np.min(np.abs(t[:, None] - begins[None, :]), axis=1) < 2e-6
    keep = ~near_join
    assert keep.sum() > 0.99 * len(t)
    # Headings are Q11.20 polynomials, so theta has Q11.20 resolution.
    compare(data[keep], ref[keep], "path", tol_th=4 * Q20)
