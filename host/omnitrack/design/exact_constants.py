"""The firmware's constants in extended precision, from the robot file's numbers alone.

omnitrack.design.model evaluates the same matrices in double with numpy, whose solves and
products go through a BLAS kernel chosen by CPU; these go through mpmath, so the values the
header rounds, and every digit it prints, are the same on every machine.
"""

import mpmath

from omnitrack.design import riccati_refine

mpf = mpmath.mpf


def _third_turns():
    return mpmath.pi / 3


def kc_t0(l) -> mpmath.matrix:
    """K_C^T(0) of Eq. (1)."""
    p3 = _third_turns()
    return mpmath.matrix(
        [
            [-mpmath.sin(p3), mpmath.cos(p3), l],
            [0, -1, l],
            [mpmath.sin(p3), mpmath.cos(p3), l],
        ]
    )


def k_g0(l, r0, alpha) -> mpmath.matrix:
    """K_G(0) of Eq. (3)."""
    p3 = _third_turns()
    return mpmath.matrix(
        [
            [-mpmath.sin(p3), 0, mpmath.sin(p3)],
            [mpmath.cos(p3), -1, mpmath.cos(p3)],
            [
                l - r0 * mpmath.sin(alpha - p3),
                l + r0 * mpmath.sin(alpha),
                l - r0 * mpmath.sin(alpha + p3),
            ],
        ]
    )


def nominal_split(robot) -> dict:
    """model.nominal_split's M1, M2V, M2W, KIN and KIN_INV, and the wheel travel per count."""
    with mpmath.workdps(riccati_refine.DIGITS):
        l, r0, alpha = (
            mpf(robot.wheel_distance_m),
            mpf(robot.load_offset_m),
            mpf(robot.load_angle_rad),
        )
        mass = mpf(robot.mass_kg) + mpf(robot.load_mass_kg)
        mg = mpmath.diag([mass, mass, mpf(robot.inertia_kgm2) + mpf(robot.load_mass_kg) * r0**2])
        t0 = mpmath.matrix(
            [[1, 0, r0 * mpmath.cos(alpha)], [0, 1, r0 * mpmath.sin(alpha)], [0, 0, 1]]
        )
        ra, r, n = (
            mpf(robot.armature_resistance_ohm),
            mpf(robot.wheel_radius_m),
            mpf(robot.gear_ratio),
        )
        kt, vs = mpf(robot.torque_constant_nm_per_a), mpf(robot.supply_voltage_v)
        input_gain = ra * r / (n * kt * vs)
        velocity_gain = ra * mpf(robot.viscous_friction_nm_s_per_rad) / (r * n * kt * vs) + n * mpf(
            robot.back_emf_v_s_per_rad
        ) / (r * vs)
        kg_inv = mpmath.inverse(k_g0(l, r0, alpha))
        kin = kc_t0(l)
        centripetal = mpmath.matrix([-r0 * mpmath.sin(alpha), r0 * mpmath.cos(alpha), 0])
        return {
            "M1": input_gain * kg_inv * mg * t0,
            "M2V": velocity_gain * kin,
            "M2W": input_gain * kg_inv * mg * centripetal,
            "KIN": kin,
            "KIN_INV": mpmath.inverse(kin),
            "WHEEL_M_PER_COUNT": 2 * mpmath.pi * r / robot.encoder_counts_per_rev,
        }
