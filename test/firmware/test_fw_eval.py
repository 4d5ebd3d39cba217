"""The fixed-point control law (omnitrack-fw-eval) against the double-precision Eq. (14) and (22)
of host/omnitrack/control.py, over random rows of the operating envelope."""

import math
import subprocess

import numpy as np
import pytest

from fw_testlib import parse_csv, run_csv, tool
from omnitrack.design import control

COLUMNS = [
    "x",
    "y",
    "th",
    "vx",
    "vy",
    "w",
    "xd",
    "yd",
    "thd",
    "vxd",
    "vyd",
    "wd",
    "axd",
    "ayd",
    "alphad",
    "robust",
]
N_RANDOM = 12000
MAX_ABS_DU = 5e-4


def envelope_rows(rng, n):
    """Rows from the operating envelope: |x|,|y| <= 10 m, any theta, |v| <= (2, 2, 3),
    |Xdd_d| <= (3, 3, 6), |e| <= 1 m, |e_theta| <= pi, |e_dot| <= 2."""

    def u(lo, hi, size=n):
        return rng.uniform(lo, hi, size)

    x, y = u(-10, 10), u(-10, 10)
    th = u(-3 * math.pi, 3 * math.pi)  # any theta, also unwrapped values
    v = np.stack([u(-2, 2), u(-2, 2), u(-3, 3)], axis=1)
    e = np.stack([u(-1, 1), u(-1, 1), u(-math.pi, math.pi)], axis=1)
    e_dot = np.stack([u(-2, 2), u(-2, 2), u(-2, 2)], axis=1)
    acc = np.stack([u(-3, 3), u(-3, 3), u(-6, 6)], axis=1)
    robust = rng.integers(0, 2, n)
    xd = np.stack([x + e[:, 0], y + e[:, 1], th + e[:, 2]], axis=1)
    vd = v + e_dot
    return np.column_stack([x, y, th, v, xd, vd, acc, robust])


def corner_rows():
    """The envelope's corners: every bound at its extreme, in both robust modes."""
    rows = []
    for sx in (-1, 1):
        for sv in (-1, 1):
            for se in (-1, 1):
                for sa in (-1, 1):
                    for robust in (0, 1):
                        th = sx * 2.5
                        v = np.array([2 * sv, -2 * sv, 3 * sv])
                        e = np.array([se, -se, se * (math.pi - 1e-6)])
                        ed = np.array([2 * se, 2 * se, -2 * se])
                        acc = np.array([3 * sa, 3 * sa, 6 * sa])
                        x = np.array([10 * sx, -10 * sx + e[1], th])
                        x[1] = -10 * sx - min(0.0, e[1]) if sx > 0 else 10 - max(0.0, e[1])
                        xd = x + e
                        rows.append(np.concatenate([x, v, xd, v + ed, acc, [robust]]))
    return np.array(rows)


def reference(robot, k_h, rows):
    u = np.empty((len(rows), 3))
    for i, r in enumerate(rows):
        u[i], _ = control.reference_u(
            robot, r[0:3], r[3:6], r[6:9], r[9:12], r[12:15], bool(r[15]), k_h=k_h
        )
    return u


def evaluate(rows, *extra):
    res = run_csv([tool("omnitrack-fw-eval"), *extra], COLUMNS, rows)
    names, data = parse_csv(res.stdout)
    assert names == ["u1", "u2", "u3", "duty1", "duty2", "duty3"]
    assert data.shape == (len(rows), 6)
    return data[:, :3], data[:, 3:]


def test_matches_double_precision_model(robot, k_h):
    rng = np.random.default_rng(20240614)
    rows = np.vstack([envelope_rows(rng, N_RANDOM), corner_rows()])
    assert np.count_nonzero(rows[:, 15] == 0) > 1000 and np.count_nonzero(rows[:, 15] == 1) > 1000
    u_fw, duty = evaluate(rows)
    u_ref = reference(robot, k_h, rows)
    du = np.abs(u_fw - u_ref)
    worst = np.unravel_index(np.argmax(du), du.shape)
    print(
        f"\nfw-eval vs control.reference_u over {len(rows)} rows: max |du| = {du.max():.3e}, "
        f"99.9th percentile = {np.percentile(du, 99.9):.3e}, "
        f"largest |u| = {np.abs(u_ref).max():.2f}"
    )
    assert du.max() <= MAX_ABS_DU, f"row {worst[0]}: {rows[worst[0]]}"
    # The robust term must matter in this envelope, or the comparison would not test Eq. (22).
    assert np.abs(u_ref[rows[:, 15] == 1]).max() > 1.0


def test_duty_is_u_clipped_at_the_supply(robot, k_h):
    rng = np.random.default_rng(7)
    rows = envelope_rows(rng, 3000)
    u_fw, duty = evaluate(rows)
    over = np.abs(u_fw) > 1.0
    assert over.any() and (~over).any()
    np.testing.assert_array_equal(duty[over], np.sign(u_fw[over]))
    np.testing.assert_array_equal(duty[~over], u_fw[~over])
    # Against the model: away from the limit by more than the tolerance, the sign is the model's.
    u_ref = reference(robot, k_h, rows)
    clear = np.abs(u_ref) > 1.0 + MAX_ABS_DU
    np.testing.assert_array_equal(duty[clear], np.sign(u_ref[clear]))


def test_lifted_limit(robot, k_h):
    rng = np.random.default_rng(11)
    rows = envelope_rows(rng, 2000)
    u_fw, duty = evaluate(rows, "--u-limit", "3")
    assert (np.abs(u_fw) > 1.0).any() and (np.abs(u_fw) > 3.0).any()
    np.testing.assert_array_equal(duty, np.clip(u_fw, -3.0, 3.0))


def test_baseline_drops_only_u_h(robot, k_h):
    rng = np.random.default_rng(3)
    rows = envelope_rows(rng, 500)
    rows[:, 15] = 1
    u_rob, _ = evaluate(rows)
    rows[:, 15] = 0
    u_base, _ = evaluate(rows)
    u_h = np.array(
        [
            control.reference_u(robot, r[0:3], r[3:6], r[6:9], r[9:12], r[12:15], True, k_h=k_h)[1]
            for r in rows
        ]
    )
    assert np.abs(u_h).max() > 0.1
    np.testing.assert_allclose(u_rob - u_base, u_h, atol=2 * MAX_ABS_DU)


@pytest.mark.parametrize(
    "body, message",
    [
        ("1,2,3\n", "line 2: expected 16 fields, got 3"),
        (
            "0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,1\n0,0,0,0,0,0,0,0,0,abc,0,0,0,0,0,1\n",
            "line 3: column 'vxd'",
        ),
        ("0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,2\n", "line 2: column 'robust'"),
        ("0,0,0,0,0,0,0,0,0,0,0,0,0,0,nan,0\n", "line 2: column 'alphad'"),
        ("0,0,0,0,0,0,5000,0,0,0,0,0,0,0,0,0\n", "line 2: column 'xd'"),
    ],
)
def test_malformed_row_names_the_line(body, message):
    res = subprocess.run(
        [str(tool("omnitrack-fw-eval"))],
        input=",".join(COLUMNS) + "\n" + body,
        capture_output=True,
        text=True,
    )
    assert res.returncode != 0
    assert message in res.stderr
    assert res.stderr.startswith("error: ")


def test_wrong_header_is_refused():
    res = subprocess.run(
        [str(tool("omnitrack-fw-eval"))], input="a,b\n1,2\n", capture_output=True, text=True
    )
    assert res.returncode != 0 and "line 1" in res.stderr
