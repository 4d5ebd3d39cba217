"""The gain design of one robot file: synthesis, firmware constants, quantisation, feasibility."""

import dataclasses
import functools

import mpmath
import numpy as np

from omnitrack import __version__
from omnitrack.design import exact_constants, feasibility, fixedpoint, model, sampling
from omnitrack.design.robot import Robot
from omnitrack.design.synthesis import Design, synthesise
from omnitrack.errors import InputError

THETA_SAMPLES = 3600


@dataclasses.dataclass
class GainSet:
    """The header needs the design and its constants; the figures of the report are computed
    when first asked for, so that `gains check` and a quiet build do not pay for them."""

    robot: Robot
    design: Design
    constants: list  # [fixedpoint.Quantised], in header order
    sampled: sampling.SampledLoop  # the loop at the control period; may carry a warning

    @functools.cached_property
    def m1_split_error(self) -> float:
        """Worst |M~1(theta) - OT_M1 Rz(-theta)| over theta, quantised."""
        m1q = next(c for c in self.constants if c.name == "M1").quantised
        return m1_split_error(self.robot, m1q)

    @functools.cached_property
    def feasibility(self) -> dict:
        return feasibility.report(self.robot)

    @functools.cached_property
    def hinf_norm(self) -> tuple:
        """(norm, rad/s of its peak) from delta to z = [Q^1/2 chi; R^1/2 u]."""
        # python-control takes a second to import: only the figures that need it pay for it
        from omnitrack.design import hinf

        return hinf.hinf_norm(self.robot, self.design.K_H)


def _objects(m, shape) -> np.ndarray:
    """An mpmath matrix (or number) as a numpy object array of the given shape."""
    if isinstance(m, mpmath.matrix):
        flat = [m[i, j] for i in range(m.rows) for j in range(m.cols)]
    else:
        flat = [m]
    out = np.empty(len(flat), dtype=object)
    out[:] = flat
    return out.reshape(shape)


def firmware_constants(robot, design) -> dict:
    """Every constant the firmware evaluates, in extended precision (numpy object arrays of
    mpmath numbers), named as in docs/interfaces.md: the values the header rounds."""
    split = exact_constants.nominal_split(robot)
    shapes = {"M1": (3, 3), "M2V": (3, 3), "M2W": (3,), "KIN": (3, 3), "KIN_INV": (3, 3)}
    return {
        "KP": _objects(mpmath.matrix([float(v) for v in robot.kp]), (3,)),
        "KD": _objects(mpmath.matrix([float(v) for v in robot.kd]), (3,)),
        "KH": _objects(design.K_H_exact, (3, 6)),
        **{name: _objects(split[name], shape) for name, shape in shapes.items()},
        "WHEEL_M_PER_COUNT": _objects(split["WHEEL_M_PER_COUNT"], ()),
    }


def m1_split_error(robot, m1_quantised) -> float:
    worst = 0.0
    for theta in np.linspace(-np.pi, np.pi, THETA_SAMPLES, endpoint=False):
        direct = model.m1(robot, theta)
        worst = max(worst, float(np.abs(direct - m1_quantised @ model.rz(-theta)).max()))
    return worst


def build(robot) -> GainSet:
    """Raises InputError for a design that fails a check or that the control period cannot
    follow (omnitrack.design.sampling)."""
    design = synthesise(robot)
    sampled = sampling.analyse(robot, design)
    if sampled.refusal:
        raise InputError(sampled.refusal)
    where = robot.path
    constants = [
        fixedpoint.quantise(name, value, where)
        for name, value in firmware_constants(robot, design).items()
    ]
    return GainSet(robot, design, constants, sampled)


def report(gs: GainSet) -> dict:
    """The JSON report: the design, every check, every constant's quantisation, feasibility."""
    d = gs.design
    eig = d.closed_loop_eigenvalues
    eig = eig[np.lexsort((eig.imag, eig.real))]
    return {
        "tool_version": __version__,
        "robot_file": gs.robot.path,
        "robot_sha256": gs.robot.sha256,
        "design": d.kind,
        "gamma": d.gamma,
        "gamma_star": d.gamma_star,
        "hinf_norm_delta_to_z": gs.hinf_norm[0],
        "hinf_norm_peak_rad_per_s": gs.hinf_norm[1],
        "P": d.P.tolist(),
        "P_eigenvalues": np.linalg.eigvalsh(d.P).tolist(),
        "K_H": d.K_H.tolist(),
        "K_P": np.diag(gs.robot.kp).tolist(),
        "K_D": np.diag(gs.robot.kd).tolist(),
        "closed_loop_eigenvalues": [[float(z.real), float(z.imag)] for z in eig],
        "riccati_residual": d.riccati_residual,
        "checks": [
            {"name": c.name, "passed": bool(c.passed), "detail": c.detail} for c in d.checks
        ],
        "m1_form": "exact split: M1(theta) = M1(0) Rz(-theta)",
        "m1_split_worst_error": gs.m1_split_error,
        "constants": [
            {
                "name": c.name,
                "format": c.format,
                "frac_bits": c.frac,
                "value": c.value.tolist(),
                "raw": c.raw.tolist(),
                "quantised": c.quantised.tolist(),
                "max_abs_error": float(np.abs(c.error).max()),
                "headroom_bits": c.headroom_bits if np.isfinite(c.headroom_bits) else None,
                "rounding_boundary_lsb": c.boundary_lsb,
            }
            for c in gs.constants
        ],
        "feasibility": gs.feasibility,
        "sampling": sampling.report(gs.sampled),
    }
