"""The paper's robot model in double precision (Eq. 1-11), written from the text.

It is the reference the fixed-point firmware is checked against, so it evaluates every
matrix directly as printed (with the errata of docs/paper-errata.md), never the split forms.
"""

import math

import numpy as np

_PHI = (math.pi / 3, math.pi, -math.pi / 3)  # wheel directions: the columns of K_G(theta)


def rz(theta: float) -> np.ndarray:
    """Rotation about z by theta, acting on (x, y, theta) vectors."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def kc_t(theta: float, l: float) -> np.ndarray:
    """K_C^T(theta) of Eq. (1): wheel rim speeds v = K_C^T(theta) Xdot_C."""
    return np.array(
        [
            [-math.sin(theta + math.pi / 3), math.cos(theta + math.pi / 3), l],
            [math.sin(theta), -math.cos(theta), l],
            [-math.sin(theta - math.pi / 3), math.cos(theta - math.pi / 3), l],
        ]
    )


def k_g(theta: float, l: float, r0: float, alpha: float) -> np.ndarray:
    """K_G(theta) of Eq. (3): maps wheel forces to the force and torque about G."""
    return np.array(
        [
            [-math.sin(theta + math.pi / 3), math.sin(theta), -math.sin(theta - math.pi / 3)],
            [math.cos(theta + math.pi / 3), -math.cos(theta), math.cos(theta - math.pi / 3)],
            [
                l - r0 * math.sin(alpha - math.pi / 3),
                l + r0 * math.sin(alpha),
                l - r0 * math.sin(alpha + math.pi / 3),
            ],
        ]
    )


def m_g(mass: float, load: float, inertia: float, r0: float) -> np.ndarray:
    """M_G of Eq. (3), with M_G(3,3) = I + m r0^2 (erratum 3)."""
    return np.diag([mass + load, mass + load, inertia + load * r0**2])


def t_mat(theta: float, r0: float, alpha: float) -> np.ndarray:
    """T(theta) of Eq. (2): Xdot_G = T(theta) Xdot_C."""
    return np.array(
        [
            [1.0, 0.0, r0 * math.cos(theta + alpha)],
            [0.0, 1.0, r0 * math.sin(theta + alpha)],
            [0.0, 0.0, 1.0],
        ]
    )


def t_dot(theta: float, thetadot: float, r0: float, alpha: float) -> np.ndarray:
    """Tdot(theta) after Eq. (4), with the factor thetadot the paper omits (erratum 2)."""
    return thetadot * np.array(
        [
            [0.0, 0.0, -r0 * math.sin(theta + alpha)],
            [0.0, 0.0, r0 * math.cos(theta + alpha)],
            [0.0, 0.0, 0.0],
        ]
    )


def input_gain(robot) -> float:
    """R_a r / (n k_t V_s): newtons of wheel force to normalised input (Eq. 11)."""
    return (
        robot.armature_resistance_ohm
        * robot.wheel_radius_m
        / (robot.gear_ratio * robot.torque_constant_nm_per_a * robot.supply_voltage_v)
    )


def velocity_gain(robot) -> float:
    """R_a F_v / (r n k_t V_s) + n k_e / (r V_s): the viscous and back-EMF term of M_2."""
    r, n, vs = robot.wheel_radius_m, robot.gear_ratio, robot.supply_voltage_v
    return robot.armature_resistance_ohm * robot.viscous_friction_nm_s_per_rad / (
        r * n * robot.torque_constant_nm_per_a * vs
    ) + n * robot.back_emf_v_s_per_rad / (r * vs)


def _geometry(robot):
    return robot.wheel_distance_m, robot.load_offset_m, robot.load_angle_rad


def m1(robot, theta: float) -> np.ndarray:
    """M_1(theta) of Eq. (11) for the robot's parameters."""
    l, r0, alpha = _geometry(robot)
    mg = m_g(robot.mass_kg, robot.load_mass_kg, robot.inertia_kgm2, r0)
    return input_gain(robot) * np.linalg.solve(
        k_g(theta, l, r0, alpha), mg @ t_mat(theta, r0, alpha)
    )


def m2(robot, theta: float, thetadot: float) -> np.ndarray:
    """M_2(theta, thetadot) of Eq. (11), with Tdot's factor thetadot (erratum 2)."""
    l, r0, alpha = _geometry(robot)
    mg = m_g(robot.mass_kg, robot.load_mass_kg, robot.inertia_kgm2, r0)
    inertial = np.linalg.solve(k_g(theta, l, r0, alpha), mg @ t_dot(theta, thetadot, r0, alpha))
    return input_gain(robot) * inertial + velocity_gain(robot) * kc_t(theta, l)


def nominal_split(robot) -> dict:
    """The constant matrices the firmware uses (docs/interfaces.md).

    K_G(theta) = Rz(theta) K_G(0) and T(theta) = Rz(theta) T(0) Rz(-theta), so exactly
    M_1(theta) = M_1(0) Rz(-theta), and M_2 Xdot = M2V Rz(-theta) Xdot + M2W thetadot^2.
    """
    l, r0, alpha = _geometry(robot)
    mg = m_g(robot.mass_kg, robot.load_mass_kg, robot.inertia_kgm2, r0)
    centripetal = r0 * np.array([-math.sin(alpha), math.cos(alpha), 0.0])
    kin = kc_t(0.0, l)
    return {
        "M1": m1(robot, 0.0),
        "M2V": velocity_gain(robot) * kin,
        "M2W": input_gain(robot) * np.linalg.solve(k_g(0.0, l, r0, alpha), mg @ centripetal),
        "KIN": kin,
        "KIN_INV": np.linalg.inv(kin),
    }
