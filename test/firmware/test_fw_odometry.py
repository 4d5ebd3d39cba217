"""Odometry (omnitrack-fw-odom) against the exact integral of a known motion: the wheel travel of
Eq. (1) is integrated finely, quantised to encoder counts, wrapped to the counter width and fed
to the core one control period at a time."""

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

from fw_testlib import PAPER_ROBOT, parse_csv, run_csv, tool
from omnitrack.design import model
from omnitrack.design.robot import load_robot

SUB = 16  # integration points per control period
DURATION_S = 20.0


def motion(t):
    """A pose with every component moving, the heading turning through +-pi several times."""
    x = 1.5 * np.sin(0.5 * t) + 0.3 * t + 5.0
    y = 0.8 * (1 - np.cos(0.7 * t)) - 1.0
    th = 0.2 + 1.2 * np.sin(0.4 * t) + 0.9 * t
    v = np.stack(
        [0.75 * np.cos(0.5 * t) + 0.3, 0.56 * np.sin(0.7 * t), 0.48 * np.cos(0.4 * t) + 0.9],
        axis=-1,
    )
    return np.stack([x, y, th], axis=-1), v


def wheel_travel(robot, t):
    """Exact rim travel of each wheel (Eq. 1), integrated on a fine grid."""
    _, v = motion(t)
    kin = model.kc_t(0.0, robot.wheel_distance_m)
    th = motion(t)[0][:, 2]
    c, s = np.cos(th), np.sin(th)
    body = np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]], axis=-1)
    rim = body @ kin.T
    return cumulative_simpson(rim, x=t, axis=0, initial=0.0)


@pytest.fixture(scope="module")
def robot():
    return load_robot(PAPER_ROBOT)


def run(robot, bits, offset, window=4):
    dt = robot.control_period_s
    n = int(round(DURATION_S / dt))
    fine = np.linspace(0.0, n * dt, n * SUB + 1)
    travel = wheel_travel(robot, fine)[::SUB]  # at each control step
    m_per_count = 2 * math.pi * robot.wheel_radius_m / robot.encoder_counts_per_rev
    counts = np.floor(travel / m_per_count).astype(np.int64) + np.asarray(offset, dtype=np.int64)
    raw = counts % (1 << bits)  # what a free-running counter shows
    if bits == 32:
        raw = np.where(raw >= 1 << 31, raw - (1 << 32), raw)  # int32 as carried in sensors_t
    x0 = motion(np.array([0.0]))[0][0]
    res = run_csv(
        [
            tool("omnitrack-fw-odom"),
            "--bits",
            str(bits),
            "--window",
            str(window),
            "--x0",
            ",".join(f"{v:.12f}" for v in x0),
        ],
        ["c1", "c2", "c3"],
        raw,
    )
    names, out = parse_csv(res.stdout)
    assert names == ["x", "y", "th", "vx", "vy", "w", "status"]
    t = np.arange(n + 1) * dt
    return t, out, raw, m_per_count


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.parametrize(
    "bits, offset", [(32, [2**31 - 40000, -(2**31) + 5, 2**32 - 7]), (16, [65000, 10, 32767])]
)
def test_pose_follows_the_exact_integral(robot, bits, offset):
    t, out, raw, m_per_count = run(robot, bits, offset)
    assert np.all(out[:, 6] == 0), "odometry reported an error"
    # The counters do wrap during the run, or the test would not cover it.
    assert np.any(np.abs(np.diff(raw, axis=0)) > (1 << (bits - 1)))
    exact, v = motion(t)
    path_len = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(exact[:, :2], axis=0), axis=1))]
    )
    # Physics bound: each wheel's count is within one count of its travel, so the heading is known
    # to three counts through KIN_INV's last row (0.788 / m each), and that heading error acts
    # along the path length.
    th_res = 3 * 0.79 * m_per_count
    err_pos = np.linalg.norm(out[:, :2] - exact[:, :2], axis=1)
    err_th = np.abs(wrap(out[:, 2] - exact[:, 2]))
    print(
        f"\n{bits}-bit counters: max pose error {err_pos.max():.2e} m over {path_len[-1]:.1f} m, "
        f"heading {err_th.max():.2e} rad"
    )
    assert np.all(err_th <= th_res + 1e-7)
    assert np.all(err_pos <= 3 * m_per_count + th_res * path_len)
    assert np.all(np.abs(out[:, 2]) <= math.pi)


def test_velocity_is_the_window_mean(robot):
    window = 4
    t, out, _, m_per_count = run(robot, 32, [0, 0, 0], window)
    dt = robot.control_period_s
    # The estimate is the mean over the last `window` periods: the true velocity half a window ago.
    _, v_mid = motion(t - window * dt / 2)
    err = np.abs(out[window:, 3:6] - v_mid[window:])
    # Two counts of quantisation over the window, through KIN_INV (row norm < 1.4).
    tol = 1.4 * 2 * m_per_count / (window * dt) + 1e-4
    print(f"\nvelocity: max error {err.max():.2e} (tolerance {tol:.2e})")
    assert err.max() <= tol
    assert np.abs(out[:, 5]).max() > 1.0  # it does turn


def test_standstill_after_wrap_moves_nothing(robot):
    rows = np.array([[65535, 0, 65534], [0, 65535, 65535], [0, 65535, 65535], [0, 65535, 65535]])
    res = run_csv(
        [tool("omnitrack-fw-odom"), "--bits", "16", "--x0", "1,2,3"], ["c1", "c2", "c3"], rows
    )
    _, out = parse_csv(res.stdout)
    # The second row is one count forward on wheel 1 and back on wheel 2, one forward on 3.
    assert np.abs(out[1, :3] - [1, 2, 3]).max() > 1e-6
    np.testing.assert_array_equal(out[2, :3], out[3, :3])
    np.testing.assert_allclose(out[0, :3], [1, 2, 3], rtol=0, atol=1e-6)
