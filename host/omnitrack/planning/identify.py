"""`omnitrack identify`: the loaded robot estimated from one run's log, by least squares on the
motor and body equations (Eq. (10) with back-EMF, viscous and Coulomb friction, as the plant
integrates them: feasibility.true_feedforward).

What the log gives is what a real robot's controller has: the bridge commands it applied
(ACTUATORS: compare counts and direction over the PWM period) and the encoder counts of every
step (SENSORS). The rims' travel, smoothed and differentiated (Savitzky-Golay), gives the body's
velocity and acceleration in its own frame (Eq. (1) is a rotation of K_C^T(0)), so no pose is
needed. The unknowns are the load's mass and offset (as r0 cos alpha, r0 sin alpha, which keep
the fit away from the angle's wrap), the armature resistance, the viscous friction and each
rim's Coulomb friction; the robot's own mass and inertia, the back-EMF constant and the wheel
geometry are the robot file's. The back-EMF constant and the viscous friction act only through
one sum, R_a F_v / k_t + k_e, on the wheel speed, so no run of commands and encoder counts tells
them apart: the fit finds the sum, and with k_e the robot file's (2 % of it), F_v. Every force
term scales with the armature resistance, so it is told from the load's mass by the robot's own
known mass and inertia, which the fit keeps fixed.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np

from omnitrack import input_files
from omnitrack.design import feasibility, model
from omnitrack.design.robot import Robot
from omnitrack.errors import InputError
from omnitrack.logs.lcmlog import LcmLog
from omnitrack.logs.log_head import peek_info
from omnitrack.logs.run_record import fingerprint, first_of_each_step
from omnitrack.messages import lcmtypes

WINDOW_S = 0.251  # the smoothing window, for the motion and the commands alike
EDGE_S = 0.5  # left out at each end, where the filter sees one side only
SATURATED = 0.98  # a step whose command reaches this share of the limit is left out
STRIDE = 8  # every STRIDE-th step is fitted: after the filter, neighbours add little but time
MIN_STEPS = 2000
NAMES = (
    "load_mass_kg",
    "load_offset_m",
    "load_angle_rad",
    "armature_resistance_ohm",
    "viscous_friction_nm_s_per_rad",
    "back_emf_v_s_per_rad",
    "coulomb_friction_n",
)


@dataclasses.dataclass(frozen=True)
class Motion:
    """What the fit sees: the applied inputs u (N, 3) and the body's motion at the same instants,
    as world-frame arrays of a pose turned by the integrated heading (the model is invariant
    under the rotation, so the start heading does not matter)."""

    u: np.ndarray
    X: np.ndarray
    V: np.ndarray
    A: np.ndarray


def _session_rows(log, cls, session):
    """The first record of each step >= 0 of the run's session, in step order."""
    which = np.flatnonzero(log.fingerprints(np.arange(log.events)) == fingerprint(cls))
    records, ok = log.fixed(which, cls)
    records = records[ok]
    return first_of_each_step(records, records["session"] == session)


def motion_of(log_path: Path, robot: Robot) -> Motion:
    """The applied inputs and the encoders' motion of a bench run's log."""
    if not Path(log_path).exists():
        raise InputError(f"{log_path}: no such log")
    input_files.check_regular(log_path, "log", None)  # a FIFO would block, a device not end
    peek = peek_info(log_path)
    if peek is None or peek[0] is None:
        raise InputError(f"{log_path}: no bench_info_t: not a bench run's log")
    info = peek[0]
    t = lcmtypes.load()
    log = LcmLog(log_path)
    sensors = _session_rows(log, t.sensors_t, info.session)
    commands = _session_rows(log, t.actuators_t, info.session)
    seq = np.intersect1d(sensors["seq"], commands["seq"])
    if len(seq) < MIN_STEPS or np.any(np.diff(seq) != 1):
        raise InputError(
            f"{log_path}: {len(seq)} steps with both a sample and a command, in order; "
            f"identification needs {MIN_STEPS} consecutive ones"
        )
    s = sensors[np.searchsorted(sensors["seq"], seq)]
    c = commands[np.searchsorted(commands["seq"], seq)]
    period = robot.control_period_s
    pwm = float(info.pwm_period_counts)
    u = c["pwm_compare"] * np.sign(c["direction"]) / pwm
    # the rims' travel from the wrapping counters
    steps = np.diff(s["encoder"].astype(np.int64), axis=0)
    steps = (steps + 2**31) % 2**32 - 2**31
    counts = np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    rim = counts * 2 * math.pi / robot.encoder_counts_per_rev * robot.wheel_radius_m
    from scipy.signal import savgol_filter

    window = int(round(WINDOW_S / period)) | 1
    v = savgol_filter(rim, window, 3, deriv=1, delta=period, axis=0)
    a = savgol_filter(rim, window, 3, deriv=2, delta=period, axis=0)
    # a command acts over its step: the motion at the step's middle
    v, a = (v[:-1] + v[1:]) / 2, (a[:-1] + a[1:]) / 2
    # the commands through the same filter: what the smoothing takes from the motion's noise it
    # takes from the commands' too, so the fit is not biased towards a lighter robot
    u = savgol_filter(u, window, 3, axis=0)[:-1]
    k_inv = np.linalg.inv(model.kc_t(0.0, robot.wheel_distance_m))
    vb, ab = v @ k_inv.T, a @ k_inv.T  # body frame: K_C^T(theta) = K_C^T(0) Rz(-theta)
    theta = np.concatenate([[0.0], np.cumsum(vb[:-1, 2]) * period])
    c_, s_ = np.cos(theta), np.sin(theta)
    w = vb[:, 2]
    # Xdot = Rz(theta) V_b, Xddot = Rz(theta) (Vdot_b + w S V_b), S the rotation's generator
    V = np.stack([c_ * vb[:, 0] - s_ * vb[:, 1], s_ * vb[:, 0] + c_ * vb[:, 1], w], axis=1)
    ax, ay = ab[:, 0] - w * vb[:, 1], ab[:, 1] + w * vb[:, 0]
    A = np.stack([c_ * ax - s_ * ay, s_ * ax + c_ * ay, ab[:, 2]], axis=1)
    X = np.stack([np.zeros_like(theta), np.zeros_like(theta), theta], axis=1)
    edge = int(round(EDGE_S / period))
    keep = np.zeros(len(u), dtype=bool)
    keep[edge : len(u) - edge : STRIDE] = True
    keep &= np.all(np.abs(u) < SATURATED * 1.0, axis=1)
    if keep.sum() < MIN_STEPS // STRIDE:
        raise InputError(f"{log_path}: too few unsaturated steps to fit ({int(keep.sum())})")
    return Motion(u[keep], X[keep], V[keep], A[keep])


def _params(p: np.ndarray, robot: Robot) -> dict:
    m, b, c, r, f1, f2, f3, q = (float(x) for x in p)
    return {
        "load_mass_kg": m,
        "load_offset_m": math.hypot(b, c),
        "load_angle_rad": math.atan2(c, b) % (2 * math.pi),
        "armature_resistance_ohm": r,
        "viscous_friction_nm_s_per_rad": q * _viscous_part(robot) / r,
        "back_emf_v_s_per_rad": robot.back_emf_v_s_per_rad,
        "coulomb_friction_n": [f1, f2, f3],
    }


def _viscous_part(robot: Robot) -> float:
    """R_a F_v of the robot file: the fit's unknown for the viscous friction is the speed term's
    R_a F_v as a ratio to it, which the force terms' R_a does not move (F_v itself would be
    correlated with R_a, and the fit would crawl)."""
    return robot.armature_resistance_ohm * robot.viscous_friction_nm_s_per_rad


def fit(motion: Motion, robot: Robot) -> dict:
    """The least-squares estimates, their standard errors (from the fit's Jacobian, as if the
    residuals were independent) and the fit's RMS residual in |u|."""
    from scipy.optimize import least_squares

    def residual(p):
        u = feasibility.true_feedforward(robot, _params(p, robot), motion.X, motion.V, motion.A)
        return (u - motion.u).ravel()

    x0 = np.array(
        [
            robot.load_mass_kg,
            robot.load_offset_m * math.cos(robot.load_angle_rad),
            robot.load_offset_m * math.sin(robot.load_angle_rad),
            robot.armature_resistance_ohm,
            0.1,
            0.1,
            0.1,
            1.0,
        ]
    )
    lo = [0.0, -1.0, -1.0, 1e-3, 0.0, 0.0, 0.0, 0.0]
    hi = [200.0, 1.0, 1.0, 10.0, 20.0, 20.0, 20.0, 100.0]
    sol = least_squares(residual, x0, bounds=(lo, hi), x_scale="jac")
    n, k = sol.fun.size, sol.x.size
    s2 = float(sol.fun @ sol.fun) / max(1, n - k)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
    except np.linalg.LinAlgError:
        raise InputError("the run does not make the parameters observable") from None
    est = _params(sol.x, robot)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    b, c = sol.x[1], sol.x[2]
    r0 = math.hypot(b, c)
    # the offset and its angle from (b, c), to first order
    grad_r = np.array([b, c]) / r0 if r0 > 0 else np.zeros(2)
    grad_a = np.array([-c, b]) / r0**2 if r0 > 0 else np.zeros(2)
    bc = cov[1:3, 1:3]
    return {
        "estimates": est,
        "standard_errors": {
            "load_mass_kg": float(sd[0]),
            "load_offset_m": float(math.sqrt(max(0.0, grad_r @ bc @ grad_r))),
            "load_angle_rad": float(math.sqrt(max(0.0, grad_a @ bc @ grad_a))),
            "armature_resistance_ohm": float(sd[3]),
            "coulomb_friction_n": [float(x) for x in sd[4:7]],
            "viscous_friction_nm_s_per_rad": _viscous_error(sol.x, cov, robot),
        },
        "rms_residual_u": math.sqrt(float(sol.fun @ sol.fun) / n),
        "samples": n // 3,
        "converged": bool(sol.success),
    }


def _viscous_error(x: np.ndarray, cov: np.ndarray, robot: Robot) -> float:
    """The standard error of F_v = q R_a F_v(file) / R_a, to first order in (R_a, q)."""
    r, q = x[3], x[7]
    c = _viscous_part(robot)
    grad = np.array([-q * c / r**2, c / r])
    block = cov[np.ix_([3, 7], [3, 7])]
    return float(math.sqrt(max(0.0, grad @ block @ grad)))


def robot_text(robot_path: Path, estimates: dict, name: str) -> str:
    """The robot file with the identified values in place (the friction per rim is the plant's,
    which a robot file does not hold: it stays in the report)."""
    import tomllib

    import tomli_w

    from omnitrack.design.plant_params import PARAMS

    data = tomllib.loads(Path(robot_path).read_text())
    data["robot"]["name"] = name
    for p in PARAMS:
        if p.name in estimates and p.robot_key is not None:
            table, key = p.robot_key
            data[table][key] = round(float(estimates[p.name]), 6)
    return tomli_w.dumps(data)
