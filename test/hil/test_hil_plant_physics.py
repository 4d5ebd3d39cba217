"""The plant against physics: energy conservation and balance, steady states, RK4 accuracy."""

import math

import numpy as np
import pytest

from hil_support import SCENARIOS, run_plant

CHANGED = [
    "--set",
    "load_mass_kg=26",
    "--set",
    "load_offset_m=0.3",
    "--set",
    f"load_angle_rad={math.pi / 3!r}",
    "--set",
    "armature_resistance_ohm=0.76",
]
NO_DAMPING = ["--set", "back_emf_v_s_per_rad=0", "--set", "viscous_friction_nm_s_per_rad=0"]

# Table 1-3 values, to derive steady states independently of the plant.
M, I, L = 40.0, 0.68, 0.423
RA, KE, KT, N, FV, VS, R = 0.56, 0.021, 0.028, 1.0, 0.054, 12.0, 0.017


@pytest.mark.parametrize("wheel_inertia", [0, 1])
def test_free_motion_keeps_kinetic_energy_and_momentum(plant_bin, wheel_inertia):
    """No input, friction, back-EMF or viscous damping: nothing acts on the body."""
    out = run_plant(
        "--open-loop",
        "0,0,0",
        "--set",
        "steps=20000",
        "--set",
        "v0=0.12,-0.05,0.9",
        "--set",
        f"include_wheel_inertia={wheel_inertia}",
        *CHANGED,
        *NO_DAMPING,
    )
    ke0, ke1 = out["kinetic_energy_initial_j"], out["kinetic_energy_final_j"]
    assert ke0 > 0.5
    assert abs(ke1 - ke0) <= 1e-9 * ke0
    if not wheel_inertia:
        # Eq. (3) with F = 0: the centre of gravity moves at constant velocity.
        np.testing.assert_allclose(out["g_velocity_final"], out["g_velocity_initial"], atol=1e-9)
    assert out["electrical_j"] == 0.0


@pytest.mark.parametrize("wheel_inertia", ["0", "1.0"])  # scenario files give numbers
def test_energy_balance_with_input_and_friction(plant_bin, wheel_inertia):
    out = run_plant(
        "--open-loop",
        "0.6,0.8,-0.4",
        "--open-loop-hz",
        "0.4",
        "--set",
        "steps=20000",
        "--set",
        "coulomb_friction_n=0.2,0.2,0.3",
        "--set",
        f"include_wheel_inertia={wheel_inertia}",
        *CHANGED,
    )
    d_ke = out["kinetic_energy_final_j"] - out["kinetic_energy_initial_j"]
    scale = out["electrical_j"]
    assert scale > 100 and out["coulomb_j"] > 0 and out["viscous_j"] > 0
    # Armature circuit, Eq. (6): V i = R_a i^2 + k_e n w i.
    assert abs(out["electrical_j"] - out["joule_j"] - out["back_emf_j"]) <= 1e-9 * scale
    # Shaft, Eq. (7): k_t n i w = d(KE) + viscous + Coulomb, within the integration tolerance.
    mech = out["motor_mech_j"]
    assert abs(mech - d_ke - out["viscous_j"] - out["coulomb_j"]) <= 1e-7 * mech
    # k_e != k_t (Table 3): the shaft gets k_t/k_e times the back-EMF power, and
    # electrical energy is not Joule heat + dissipation + d(KE).
    assert mech == pytest.approx(out["back_emf_j"] * 0.028 / 0.021, rel=1e-9)
    balance_gap = out["electrical_j"] - (
        out["joule_j"] + d_ke + out["viscous_j"] + out["coulomb_j"]
    )
    assert balance_gap == pytest.approx(-(0.028 / 0.021 - 1) * out["back_emf_j"], rel=1e-6)


def _force_and_damping():
    b = N * KT * VS / (R * RA)  # rim force per unit u, Eq. (9)
    c = FV / R**2 + N**2 * KE * KT / (R**2 * RA)  # rim force per m/s
    return b, c


def test_steady_spin_matches_eq9(plant_bin):
    """Equal inputs, no load offset: the robot spins at l thetadot = (b / c) u."""
    u = 0.5
    out = run_plant(
        "--open-loop", f"{u},{u},{u}", "--set", "steps=20000", "--set", "load_offset_m=0"
    )
    b, c = _force_and_damping()
    spins = out["pose_final"][2] / 20.0
    # After 20 s (time constants below 0.1 s) the mean rate sits within 1 % of the final one.
    assert out["g_velocity_final"][2] == pytest.approx(b * u / (c * L), rel=1e-6)
    assert spins == pytest.approx(b * u / (c * L), rel=1e-2)


def test_steady_translation_matches_eq1_and_eq9(plant_bin):
    """u = K_C^T(0) d / |.|: the robot drives at Xdot = (b/c) K_C^T(0)^-1 u, heading unchanged."""
    kct = np.array(
        [
            [-math.sin(math.pi / 3), math.cos(math.pi / 3), L],
            [0.0, -1.0, L],
            [math.sin(math.pi / 3), math.cos(math.pi / 3), L],
        ]
    )
    u = kct @ np.array([0.3, -0.2, 0.0])
    b, c = _force_and_damping()
    out = run_plant(
        "--open-loop",
        ",".join(repr(float(v)) for v in u),
        "--set",
        "steps=10000",
        "--set",
        "load_offset_m=0",
    )
    np.testing.assert_allclose(
        out["g_velocity_final"], (b / c) * np.linalg.solve(kct, u), atol=1e-9
    )


def test_rk4_substeps_converge(plant_bin):
    args = [
        "--open-loop",
        "0.9,-0.7,0.5",
        "--open-loop-hz",
        "1.3",
        "--set",
        "steps=5000",
        *CHANGED,
        "--set",
        "coulomb_friction_n=0.2,0.2,0.3",
    ]
    poses = {
        n: np.array(run_plant(*args, "--set", f"substeps={n}")["pose_final"]) for n in (1, 4, 64)
    }
    err1 = np.abs(poses[1] - poses[64]).max()
    err4 = np.abs(poses[4] - poses[64]).max()
    assert err4 < 1e-8
    assert err4 < err1


@pytest.mark.parametrize(
    "arg, cause",
    [
        ("mass_kg=-1", "mass_kg: must be > 0"),
        ("wheel_radius_m=abc", "wheel_radius_m: not a finite number"),
        ("no_such_key=1", "unknown parameter 'no_such_key'"),
        ("coulomb_friction_n=0.1,0.2", "coulomb_friction_n: not three numbers"),
    ],
)
def test_bad_parameters_are_refused_in_one_line(plant_bin, arg, cause):
    proc = run_plant("--open-loop", "0,0,0", "--set", arg, check=False)
    assert proc.returncode == 2
    assert proc.stderr.splitlines()[0].startswith("error: ")
    assert cause in proc.stderr.splitlines()[0]
    assert proc.stdout == ""


@pytest.mark.parametrize("plant", ["primitive", "changed"])
@pytest.mark.parametrize(
    "state", [((1.0, 2.0, 0.7), (0.1, -0.05, 0.3)), ((-3.0, 0.5, -2.9), (-0.2, 0.15, -0.8))]
)
def test_acceleration_matches_eq11_of_the_host_model(plant_bin, plant, state):
    """The C++ plant (Eq. 3-10) against omnitrack.design.model (Eq. 11, written separately):
    M_1 Xdd + M_2 Xdot + D = U, with D = R_a r / (n k_t V_s) F_friction."""
    from omnitrack.design import model
    from omnitrack.hil.board import beside
    from omnitrack.hil.scenario import load_scenario
    from omnitrack.hil.target import posix_firmware

    sc = load_scenario(SCENARIOS / "circle.toml")
    pwm = beside(posix_firmware()).pwm_period_counts
    params = sc.plant_params(plant, pwm_period_counts=pwm)
    robot = sc.robot.replace(
        **{
            k: params[k]
            for k in ("load_mass_kg", "load_offset_m", "load_angle_rad", "armature_resistance_ohm")
        }
    )
    (x, v), u = state, [0.3, -0.2, 0.5]
    sets = [
        f"{k}={','.join(map(repr, val)) if isinstance(val, list) else repr(val)}"
        for k, val in params.items()
        if k not in ("x0", "seed")
    ]
    out = run_plant(
        "--derivative",
        ",".join(map(repr, u)),
        *sum((["--set", s] for s in sets), []),
        "--set",
        f"x0={x[0]!r},{x[1]!r},{x[2]!r}",
        "--set",
        f"v0={v[0]!r},{v[1]!r},{v[2]!r}",
    )
    rim = model.kc_t(x[2], robot.wheel_distance_m) @ np.array(v)
    np.testing.assert_allclose(out["rim_speed"], rim, atol=1e-14)
    friction = np.array(params["coulomb_friction_n"]) * np.sign(rim)  # |v| >> 1 mm/s here
    d = model.input_gain(robot) * friction
    lhs = (
        model.m1(robot, x[2]) @ np.array(out["xddot"])
        + model.m2(robot, x[2], v[2]) @ np.array(v)
        + d
    )
    np.testing.assert_allclose(lhs, u, rtol=0, atol=1e-12)
