"""The error system of Eq. (21) and the record of a compensator designed for it, with its checks.

Both syntheses build on it: the paper's Eq. (22)-(23) (omnitrack.design.synthesis) and the
textbook H-infinity state feedback (omnitrack.design.hinf).
"""

import dataclasses

import numpy as np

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
    kind: str = "paper"  # the robot file's [controller] design
    gamma: float = 1.0  # the paper's gamma of Eq. (23), or the textbook design's norm bound
    gamma_star: float | None = None  # the textbook design's optimum
    K_H_exact: object = None  # K_H in extended precision (mpmath), what the header rounds

    @property
    def verified(self) -> bool:
        return all(c.passed for c in self.checks)


def error_dynamics(robot):
    """A and B1 of Eq. (21) with the stable sign (erratum 1): A = [[0, I], [-K_P, -K_D]]."""
    z, i = np.zeros((3, 3)), np.eye(3)
    A = np.block([[z, i], [-np.diag(robot.kp), -np.diag(robot.kd)]])
    B1 = np.vstack([z, -i])
    return A, B1
