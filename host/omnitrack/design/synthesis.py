"""H-infinity compensator synthesis: Eq. (18)-(23) in the stable sign convention, verified.

Eq. (23), P A + A^T P + P B1 (gamma^2 I - 2 R^-1) B1^T P + Q = 0, is the standard continuous
algebraic Riccati equation with input matrix B1 and input weight (2 R^-1 - gamma^2 I)^-1.
"""

import dataclasses
import warnings

import numpy as np
import scipy.linalg

from omnitrack.errors import InputError

RESIDUAL_LIMIT = 1e-9


@dataclasses.dataclass
class Check:
    name: str
    passed: bool
    detail: str


@dataclasses.dataclass
class Design:
    A: np.ndarray
    B1: np.ndarray
    P: np.ndarray
    K_H: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    riccati_residual: float
    checks: list

    @property
    def verified(self) -> bool:
        return all(c.passed for c in self.checks)


def error_dynamics(robot):
    """A and B1 of Eq. (21) with the stable sign (erratum 1): A = [[0, I], [-K_P, -K_D]]."""
    z, i = np.zeros((3, 3)), np.eye(3)
    A = np.block([[z, i], [-np.diag(robot.kp), -np.diag(robot.kd)]])
    B1 = np.vstack([z, -i])
    return A, B1


def riccati_residual(robot, A, B1, P) -> float:
    """Frobenius norm of Eq. (23)'s left side over the sum of its terms' norms."""
    g = robot.gamma**2 * np.eye(3) - 2 * np.linalg.inv(robot.R)
    terms = [P @ A, A.T @ P, P @ B1 @ g @ B1.T @ P, robot.Q]
    return float(np.linalg.norm(sum(terms)) / sum(np.linalg.norm(t) for t in terms))


def synthesise(robot) -> Design:
    """Solves Eq. (23) and runs every check of the design; raises InputError if one fails."""
    A, B1 = error_dynamics(robot)
    r_inv = np.linalg.inv(robot.R)
    weight = 2 * r_inv - robot.gamma**2 * np.eye(3)
    where = f"{robot.path}: controller"
    if np.linalg.eigvalsh(weight).min() <= 0:
        raise InputError(f"{where}.gamma: 2 R^-1 - gamma^2 I is not positive definite")
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            P = scipy.linalg.solve_continuous_are(A, B1, robot.Q, np.linalg.inv(weight))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError(f"{where}: Eq. (23) has no stabilising solution ({exc})") from None
    if not np.all(np.isfinite(P)):
        raise InputError(f"{where}: Eq. (23) has no stabilising solution (non-finite P)")
    K_H = -r_inv @ B1.T @ P
    a_cl = A - B1 @ r_inv @ B1.T @ P
    eig_cl = np.linalg.eigvals(a_cl)
    eig_p = np.linalg.eigvalsh((P + P.T) / 2)
    residual = riccati_residual(robot, A, B1, P)
    asym = float(np.abs(P - P.T).max() / np.abs(P).max())
    checks = [
        Check(
            "P = P^T > 0",
            asym < 1e-12 and eig_p.min() > 0,
            f"asymmetry {asym:.1e}, min eigenvalue {eig_p.min():.6g}",
        ),
        Check(
            "relative residual of Eq. (23) <= 1e-9", residual <= RESIDUAL_LIMIT, f"{residual:.3e}"
        ),
        Check(
            "Q - I > 0 (Eq. 24)",
            np.linalg.eigvalsh(robot.Q - np.eye(6)).min() > 0,
            f"min eigenvalue {np.linalg.eigvalsh(robot.Q - np.eye(6)).min():.6g}",
        ),
        Check(
            "2 R^-1 - gamma^2 I > 0",
            np.linalg.eigvalsh(weight).min() > 0,
            f"min eigenvalue {np.linalg.eigvalsh(weight).min():.6g}",
        ),
        Check(
            "A - B1 R^-1 B1^T P is Hurwitz",
            eig_cl.real.max() < 0,
            f"max real part {eig_cl.real.max():.6g}",
        ),
    ]
    design = Design(A, B1, P, K_H, eig_cl, residual, checks)
    failed = [c for c in checks if not c.passed]
    if failed:
        raise InputError(f"{where}: design check failed: {failed[0].name} ({failed[0].detail})")
    return design
