"""The Riccati solution of Eq. (23) against independent solvers, and every design check."""

import numpy as np
import pytest

from host_support import PAPER_ROBOT
from omnitrack.design.robot import load_robot
from omnitrack.design.synthesis import error_dynamics, riccati_residual, synthesise


def hamiltonian_solution(robot):
    """Stabilising solution from the stable invariant subspace of the Hamiltonian matrix."""
    A, B1 = error_dynamics(robot)
    S = B1 @ (2 * np.linalg.inv(robot.R) - robot.gamma**2 * np.eye(3)) @ B1.T
    H = np.block([[A, -S], [-robot.Q, -A.T]])
    w, v = np.linalg.eig(H)
    stable = v[:, w.real < 0]
    assert stable.shape[1] == 6
    X1, X2 = stable[:6], stable[6:]
    return np.real(X2 @ np.linalg.inv(X1))


@pytest.fixture(scope="module")
def paper():
    robot = load_robot(PAPER_ROBOT)
    return robot, synthesise(robot)


def test_matches_hamiltonian_subspace(paper):
    robot, design = paper
    P = hamiltonian_solution(robot)
    np.testing.assert_allclose(design.P, P, rtol=1e-9, atol=1e-12)


def test_matches_python_control_care(paper):
    control = pytest.importorskip("control")
    robot, design = paper
    A, B1 = error_dynamics(robot)
    r_tilde = np.linalg.inv(2 * np.linalg.inv(robot.R) - robot.gamma**2 * np.eye(3))
    X, _, _ = control.care(A, B1, robot.Q, r_tilde)
    np.testing.assert_allclose(design.P, X, rtol=1e-9, atol=1e-12)


def test_riccati_equation_23_holds_as_printed(paper):
    robot, design = paper
    A, B1 = error_dynamics(robot)
    g = robot.gamma**2 * np.eye(3) - 2 * np.linalg.inv(robot.R)
    lhs = design.P @ A + A.T @ design.P + design.P @ B1 @ g @ B1.T @ design.P + robot.Q
    assert np.abs(lhs).max() < 1e-12
    assert design.riccati_residual <= 1e-9
    assert riccati_residual(robot, A, B1, design.P) == design.riccati_residual


def test_every_check_holds_for_paper_robot(paper):
    robot, design = paper
    assert [c.name for c in design.checks] == [
        "P = P^T > 0",
        "relative residual of Eq. (23) <= 1e-9",
        "Q - I > 0 (Eq. 24)",
        "2 R^-1 - gamma^2 I > 0",
        "A - B1 R^-1 B1^T P is Hurwitz",
    ]
    assert all(c.passed for c in design.checks)
    P = design.P
    assert np.array_equal(P, P.T) or np.abs(P - P.T).max() < 1e-14
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.linalg.eigvalsh(robot.Q - np.eye(6)).min() > 0


def test_gain_and_closed_loop_follow_from_p(paper):
    robot, design = paper
    A, B1 = error_dynamics(robot)
    # A is the stable error dynamics of erratum 1
    assert np.linalg.eigvals(A).real.max() < 0
    np.testing.assert_allclose(design.K_H, -np.linalg.inv(robot.R) @ B1.T @ design.P)
    a_cl = A + B1 @ design.K_H
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(a_cl)), np.sort_complex(design.closed_loop_eigenvalues)
    )
    assert design.closed_loop_eigenvalues.real.max() < 0
    # the compensator must make the loop faster than the bare feedback of Eq. (14)
    assert design.closed_loop_eigenvalues.real.max() < np.linalg.eigvals(A).real.max()
