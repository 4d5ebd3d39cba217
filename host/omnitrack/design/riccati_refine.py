"""Newton (Kleinman) refinement of a Riccati solution in extended precision.

LAPACK solves the Riccati equation in double, and its last bits depend on the BLAS kernel that
numpy picked for the CPU. A few Newton steps at DIGITS decimal digits, started from that
solution, converge quadratically to the exact one, so the gains derived from it are the same
numbers on every machine: the refined solution rounds to the same doubles everywhere.

Both designs solve A^T X + X A - X S X + Q = 0 with S = B1 W B1^T: W = 2 R^-1 - gamma^2 I for
the paper's Eq. (23), W = R^-1 - gamma^-2 I for the textbook H-infinity design.
"""

import mpmath
import numpy as np

from omnitrack.errors import InputError

DIGITS = 50
CONVERGED = mpmath.mpf(10) ** (20 - DIGITS)  # relative size of the last Newton correction
STEPS_MAX = 6  # from a double solution, two steps reach CONVERGED


def mp_matrix(a) -> mpmath.matrix:
    """An mpmath matrix holding the doubles of `a` exactly."""
    rows = np.atleast_2d(np.asarray(a, dtype=float))
    return mpmath.matrix([[mpmath.mpf(float(v)) for v in row] for row in rows])


def to_array(m: mpmath.matrix) -> np.ndarray:
    """The nearest doubles of an mpmath matrix (correctly rounded, so machine-independent)."""
    return np.array([[float(m[i, j]) for j in range(m.cols)] for i in range(m.rows)])


def error_system(kp, kd):
    """A and B1 of Eq. (21), exactly (omnitrack.design.error_system builds the same in double)."""
    a = mpmath.zeros(6, 6)
    b1 = mpmath.zeros(6, 3)
    for i in range(3):
        a[i, i + 3] = 1
        a[i + 3, i] = -mpmath.mpf(float(kp[i]))
        a[i + 3, i + 3] = -mpmath.mpf(float(kd[i]))
        b1[i + 3, i] = -1
    return a, b1


def quadratic_weight(robot, kind: str, gamma: float) -> mpmath.matrix:
    """W of S = B1 W B1^T for the design `kind` ("paper" or "hinf") at gamma."""
    r_inv = mpmath.inverse(mp_matrix(robot.R))
    g = mpmath.mpf(float(gamma))
    if kind == "hinf":
        return r_inv - mpmath.eye(3) / g**2
    return 2 * r_inv - g**2 * mpmath.eye(3)


def _lyapunov(a: mpmath.matrix, c: mpmath.matrix) -> mpmath.matrix:
    """The symmetric Y with A^T Y + Y A = -C, by its n(n+1)/2 upper-triangle unknowns."""
    n = a.rows
    index = [(i, j) for i in range(n) for j in range(i, n)]
    lhs = mpmath.zeros(len(index), len(index))
    for col, (i, j) in enumerate(index):
        e = mpmath.zeros(n, n)
        e[i, j] = e[j, i] = 1
        image = a.T * e + e * a
        for row, (p, q) in enumerate(index):
            lhs[row, col] = image[p, q]
    rhs = mpmath.matrix([-c[p, q] for p, q in index])
    y = mpmath.lu_solve(lhs, rhs)
    out = mpmath.zeros(n, n)
    for k, (i, j) in enumerate(index):
        out[i, j] = out[j, i] = y[k]
    return out


def _max_abs(m: mpmath.matrix):
    return max(abs(m[i, j]) for i in range(m.rows) for j in range(m.cols))


def refine(robot, kind: str, gamma: float, x0, where: str) -> mpmath.matrix:
    """The Riccati solution near the double `x0`, exact to about DIGITS - 20 digits.

    Raises InputError if Newton's iteration does not converge from x0 (x0 is then not the
    stabilising solution, or the equation is too ill-conditioned to trust its digits)."""
    with mpmath.workdps(DIGITS):
        a, b1 = error_system(robot.kp, robot.kd)
        s = b1 * quadratic_weight(robot, kind, gamma) * b1.T
        q = mp_matrix(robot.Q)
        x = mp_matrix((np.asarray(x0) + np.asarray(x0).T) / 2)
        for _ in range(STEPS_MAX):
            x_next = _lyapunov(a - s * x, x * s * x + q)
            step = _max_abs(x_next - x) / _max_abs(x_next)
            x = x_next
            if step <= CONVERGED:
                return x
    raise InputError(f"{where}: the Riccati solution does not refine in extended precision")


def gain(robot, x: mpmath.matrix) -> mpmath.matrix:
    """K_H = -R^-1 B1^T X of Eq. (22), exactly; B1^T X = -X[3:6, :]."""
    with mpmath.workdps(DIGITS):
        lower = mpmath.matrix([[x[i, j] for j in range(6)] for i in range(3, 6)])
        return mpmath.inverse(mp_matrix(robot.R)) * lower
