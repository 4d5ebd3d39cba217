"""Over random physical parameter sets, the tool either verifies its result or refuses clearly."""

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from omnitrack.cli import main
from omnitrack.design.robot import load_robot
from test_header_and_feasibility import parse_header
from test_synthesis import hamiltonian_solution

positive = lambda lo, hi: st.floats(lo, hi, allow_nan=False)  # noqa: E731

ROBOT_TEMPLATE = """
[robot]
name = "random_robot"
mass_kg = {mass}
inertia_kgm2 = {inertia}
wheel_distance_m = {l}
width_m = 0.7
length_m = 0.6
height_m = 0.3
max_load_kg = 40
[load]
mass_kg = {load}
offset_m = {r0}
angle_rad = {alpha}
[motor]
armature_resistance_ohm = {ra}
back_emf_v_s_per_rad = {ke}
torque_constant_nm_per_a = {kt}
gear_ratio = {n}
wheel_inertia_kgm2 = 0.01
viscous_friction_nm_s_per_rad = {fv}
supply_voltage_v = {vs}
wheel_radius_m = {r}
[controller]
kp_per_s2 = [{kp}, {kp}, {kpt}]
kd_per_s = [{kd}, {kd}, {kdt}]
r_weight = [{rx}, {rx}, {rt}]
q_weight = [{q1}, {q1}, {q2}, {q3}, {q3}, {q4}]
gamma = {gamma}
[timing]
control_period_s = 0.001
[encoder]
counts_per_rev = {cpr}
"""

params = st.fixed_dictionaries(
    {
        "mass": positive(0.5, 500),
        "inertia": positive(0.01, 50),
        "l": positive(0.05, 2),
        "load": positive(0, 100),
        "r0": positive(0, 0.5),
        "alpha": positive(-3.2, 3.2),
        "ra": positive(0.05, 10),
        "ke": positive(0.001, 1),
        "kt": positive(0.001, 1),
        "n": positive(1, 100),
        "fv": positive(0, 1),
        "vs": positive(3, 60),
        "r": positive(0.005, 0.3),
        "kp": positive(0.1, 50),
        "kpt": positive(0.1, 50),
        "kd": positive(0.1, 50),
        "kdt": positive(0.1, 50),
        "rx": positive(0.05, 10),
        "rt": positive(0.05, 10),
        "q1": positive(0.5, 100),
        "q2": positive(0.5, 100),
        "q3": positive(0.5, 100),
        "q4": positive(0.5, 100),
        "gamma": positive(0.01, 5),
        "cpr": st.integers(16, 1 << 20),
    }
)


PAPER_LIKE = {
    "mass": 40.0,
    "inertia": 0.68,
    "l": 0.423,
    "load": 6.0,
    "r0": 0.2,
    "alpha": 1.5708,
    "ra": 0.56,
    "ke": 0.021,
    "kt": 0.028,
    "n": 1.0,
    "fv": 0.054,
    "vs": 12.0,
    "r": 0.017,
    "kp": 1.3066,
    "kpt": 4.11,
    "kd": 1.64,
    "kdt": 2.11,
    "rx": 1.24,
    "rt": 0.84,
    "q1": 1.57,
    "q2": 1.23,
    "q3": 1.13,
    "q4": 1.1,
    "gamma": 1.0,
    "cpr": 8192,
}


# derandomize: CI explores the same examples every run; new seeds are explored by changing it.
@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(p=params)
@example(p=PAPER_LIKE)
@example(p={**PAPER_LIKE, "r0": 2.2e-311})  # a subnormal offset once overflowed the format choice
def test_verified_header_or_clear_refusal(p, tmp_path, capsys):
    robot_file = tmp_path / "random_robot.toml"
    robot_file.write_text(ROBOT_TEMPLATE.format(**{k: repr(v) for k, v in p.items()}))
    header = tmp_path / "random_robot_gains.h"
    header.unlink(missing_ok=True)
    status = main(["gains", "build", str(robot_file), "-o", str(header), "--quiet"])
    err = capsys.readouterr().err
    if status == 2:
        assert not header.exists()
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {robot_file}: ")
        return
    assert status == 0, err
    # independently verify what was emitted
    robot = load_robot(robot_file)
    P = hamiltonian_solution(robot)
    assert np.linalg.eigvalsh(P).min() > 0
    k_h = np.linalg.inv(robot.R) @ P[3:, :]
    a = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.diag(robot.kp), -np.diag(robot.kd)]])
    a_cl = a - np.vstack([np.zeros((3, 3)), np.eye(3)]) @ k_h
    assert np.linalg.eigvals(a_cl).real.max() < 0
    assert np.linalg.eigvalsh(robot.Q - np.eye(6)).min() > 0
    assert np.linalg.eigvalsh(2 * np.linalg.inv(robot.R) - robot.gamma**2 * np.eye(3)).min() > 0
    decoded = parse_header(header.read_text())
    lsb = 2.0 ** -int(header.read_text().split("#define OT_KH_FRAC ")[1].split()[0])
    np.testing.assert_allclose(decoded["KH"], k_h, atol=lsb + 1e-9 * np.abs(k_h).max())
