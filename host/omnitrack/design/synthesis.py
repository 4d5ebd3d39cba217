"""H-infinity compensator synthesis: Eq. (18)-(23) in the stable sign convention, verified.

A robot file's [controller] design chooses the synthesis: "paper" (the default) solves Eq. (23)
here; "hinf" is the textbook gamma-optimal state feedback of omnitrack.design.hinf.

Eq. (23), P A + A^T P + P B1 (gamma^2 I - 2 R^-1) B1^T P + Q = 0, is the standard continuous
algebraic Riccati equation with input matrix B1 and input weight (2 R^-1 - gamma^2 I)^-1.
scipy solves it in double; omnitrack.design.riccati_refine then refines that solution in
extended precision, so that P and K_H do not depend on the CPU's BLAS kernel.
"""

import warnings

import numpy as np
import scipy  # its submodules load on first use: the CLI starts without them

from omnitrack.design import riccati_refine
from omnitrack.design.error_system import RESIDUAL_LIMIT, Check, Design, error_dynamics
from omnitrack.errors import InputError


def riccati_residual(robot, A, B1, P) -> float:
    """Frobenius norm of Eq. (23)'s left side over the sum of its terms' norms."""
    g = robot.gamma**2 * np.eye(3) - 2 * np.linalg.inv(robot.R)
    terms = [P @ A, A.T @ P, P @ B1 @ g @ B1.T @ P, robot.Q]
    return float(np.linalg.norm(sum(terms)) / sum(np.linalg.norm(t) for t in terms))


def synthesise(robot) -> Design:
    """The design the robot file asks for; raises InputError if one of its checks fails."""
    if robot.design == "hinf":
        # python-control takes a second to import: only the textbook design pays for it
        from omnitrack.design import hinf

        return hinf.synthesise(robot)
    return _synthesise_paper(robot)


def _synthesise_paper(robot) -> Design:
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
    exact = riccati_refine.refine(robot, "paper", robot.gamma, P, where)
    P = riccati_refine.to_array(exact)
    K_H_exact = riccati_refine.gain(robot, exact)
    K_H = riccati_refine.to_array(K_H_exact)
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
    design = Design(A, B1, P, K_H, eig_cl, residual, checks, gamma=robot.gamma, K_H_exact=K_H_exact)
    failed = [c for c in checks if not c.passed]
    if failed:
        raise InputError(f"{where}: design check failed: {failed[0].name} ({failed[0].detail})")
    return design
