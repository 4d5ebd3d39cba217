"""`omnitrack gains build|check`: bad input exits 2 with one line naming the key, writing
nothing."""

import json
import re
import subprocess

import numpy as np
import pytest

from host_support import PAPER_HEADER, PAPER_ROBOT, ROOT
from omnitrack.cli import main

BAD_CASES = [
    # (id, substitution on the paper robot file, key the message must name, condition text)
    ("missing-key", ("mass_kg = 40.0", "# no mass"), "robot.mass_kg", "missing key"),
    ("wrong-type", ("mass_kg = 40.0", 'mass_kg = "heavy"'), "robot.mass_kg", "must be a number"),
    ("zero-mass", ("mass_kg = 40.0", "mass_kg = 0.0"), "robot.mass_kg", "must be > 0"),
    (
        "negative-inertia",
        ("inertia_kgm2 = 0.68", "inertia_kgm2 = -0.68"),
        "robot.inertia_kgm2",
        "> 0",
    ),
    (
        "zero-resistance",
        ("armature_resistance_ohm = 0.56", "armature_resistance_ohm = 0"),
        "motor.armature_resistance_ohm",
        "> 0",
    ),
    (
        "negative-wheel-radius",
        ("wheel_radius_m = 0.017", "wheel_radius_m = -0.017"),
        "motor.wheel_radius_m",
        "> 0",
    ),
    (
        "zero-supply",
        ("supply_voltage_v = 12.0", "supply_voltage_v = 0.0"),
        "motor.supply_voltage_v",
        "> 0",
    ),
    (
        "r-not-symmetric",
        (
            "r_weight = [1.24, 1.24, 0.84]",
            "r_weight = [[1.24, 0.5, 0], [0, 1.24, 0], [0, 0, 0.84]]",
        ),
        "controller.r_weight",
        "symmetric positive definite",
    ),
    (
        "r-not-definite",
        ("r_weight = [1.24, 1.24, 0.84]", "r_weight = [1.24, -1.24, 0.84]"),
        "controller.r_weight",
        "symmetric positive definite",
    ),
    ("q-minus-i", ("1.13, 1.13, 1.10]", "1.13, 1.13, 0.92]"), "controller.q_weight", "Q - I"),
    ("gamma-too-large", ("gamma = 1.0 ", "gamma = 1.3 "), "controller.gamma", "2 R^-1 - gamma^2 I"),
    (
        "design-unknown",
        ("gamma = 1.0 ", 'design = "lqr"\ngamma = 1.0 '),
        "controller.design",
        """must be "paper" or "hinf", got 'lqr'""",
    ),
    (
        "design-not-a-string",
        ("gamma = 1.0 ", "design = 2\ngamma = 1.0 "),
        "controller.design",
        """must be "paper" or "hinf", got 2""",
    ),
    (
        "design-wrong-case",
        ("gamma = 1.0 ", 'design = "HINF"\ngamma = 1.0 '),
        "controller.design",
        "got 'HINF'",
    ),
    (
        "hinf-with-gamma",
        ("gamma = 1.0 ", 'design = "hinf"\ngamma = 1.0 '),
        "controller.gamma",
        'not read by design = "hinf"',
    ),
    (
        # beyond the weights' range: no Riccati solve is tried on it
        "weight-out-of-range",
        (
            "q_weight = [1.57, 1.57, 1.23, 1.13, 1.13, 1.10]",
            "q_weight = [1e300, 1e300, 1e300, 1e300, 1e300, 1e300]",
        ),
        "controller.q_weight",
        "must lie in",
    ),
    (
        # a wheel of 1 nm is beyond the physical range (the M2V it gave overflowed Q formats)
        "radius-out-of-range",
        ("wheel_radius_m = 0.017", "wheel_radius_m = 1e-9"),
        "motor.wheel_radius_m",
        "must lie in",
    ),
    (
        # within the ranges, a constant the firmware's Q formats cannot hold
        "constant-overflow",
        (
            "viscous_friction_nm_s_per_rad = 0.054  # F_v\nsupply_voltage_v = 12.0",
            "viscous_friction_nm_s_per_rad = 100.0\nsupply_voltage_v = 0.001",
        ),
        "M2V",
        "overflows",
    ),
    ("not-toml", ("[robot]", "[robot"), "", "not valid TOML"),
    (
        "encoder-counts-not-integer",
        ("counts_per_rev = 8192", "counts_per_rev = 8192.5"),
        "encoder.counts_per_rev",
        "positive integer",
    ),
    (
        "pwm-period-in-robot-file",
        ("[encoder]", "[hardware]\npwm_period_counts = 4096\n[encoder]"),
        "hardware",
        "no longer in the robot file: the PWM period is the board's",
    ),
    ("unknown-table", ("[encoder]", "[wheels]\nn = 3\n[encoder]"), "wheels", "unknown table"),
    (
        "unknown-key",
        ("mass_kg = 40.0", "mass_kg = 40.0\nmass_lb = 88"),
        "robot.mass_lb",
        "unknown key",
    ),
]


@pytest.mark.parametrize("case", BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_bad_input_exits_2_naming_the_key(case, tmp_path, paper_text, omnitrack_cmd):
    _, (old, new), key, condition = case
    assert old in paper_text
    robot = tmp_path / "bad.toml"
    robot.write_text(paper_text.replace(old, new, 1))
    header, report = tmp_path / "out.h", tmp_path / "out.json"
    proc = subprocess.run(
        omnitrack_cmd + ["gains", "build", str(robot), "-o", str(header), "--report", str(report)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: {robot}: ")
    assert key in lines[0] and condition in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_missing_robot_file(tmp_path, omnitrack_cmd):
    proc = subprocess.run(
        omnitrack_cmd
        + ["gains", "build", str(tmp_path / "none.toml"), "-o", str(tmp_path / "x.h")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "cannot read" in proc.stderr
    assert not (tmp_path / "x.h").exists()


def test_failed_build_keeps_existing_header(tmp_path, paper_text):
    header = tmp_path / "keep.h"
    header.write_text("previous\n")
    robot = tmp_path / "bad.toml"
    robot.write_text(paper_text.replace("gamma = 1.0 ", "gamma = 2.0 "))
    assert main(["gains", "build", str(robot), "-o", str(header)]) == 2
    assert header.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml", "keep.h"]


def test_committed_header_regenerates_byte_for_byte(tmp_path):
    out = tmp_path / "paper_robot_gains.h"
    assert (
        main(["gains", "build", str(PAPER_ROBOT.relative_to(ROOT)), "-o", str(out), "--quiet"]) == 0
    )
    assert out.read_bytes() == PAPER_HEADER.read_bytes()


def test_build_is_deterministic(tmp_path):
    a, b = tmp_path / "a.h", tmp_path / "b.h"
    for out in (a, b):
        assert main(["gains", "build", str(PAPER_ROBOT), "-o", str(out), "--quiet"]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert not re.search(r"20\d\d-\d\d-\d\d", a.read_text())


def test_check_accepts_match_and_rejects_edit(tmp_path, capsys):
    assert main(["gains", "check", str(PAPER_ROBOT.relative_to(ROOT)), str(PAPER_HEADER)]) == 0
    edited = tmp_path / "edited.h"
    edited.write_text(
        PAPER_HEADER.read_text().replace("#define OT_KP_FRAC", "#define OT_KP_FRAC 1 //")
    )
    assert main(["gains", "check", str(PAPER_ROBOT), str(edited)]) == 1
    assert "does not match" in capsys.readouterr().err


def test_report_holds_design(tmp_path):
    report = tmp_path / "r.json"
    assert (
        main(
            [
                "gains",
                "build",
                str(PAPER_ROBOT),
                "-o",
                str(tmp_path / "h.h"),
                "--report",
                str(report),
                "--quiet",
            ]
        )
        == 0
    )
    data = json.loads(report.read_text())
    P, K_H = np.array(data["P"]), np.array(data["K_H"])
    assert P.shape == (6, 6) and K_H.shape == (3, 6)
    assert len(data["closed_loop_eigenvalues"]) == 6
    assert data["riccati_residual"] <= 1e-9
    assert all(c["passed"] for c in data["checks"])
    # every constant's quantisation error is within half an LSB of its format
    for c in data["constants"]:
        assert c["max_abs_error"] <= 2.0 ** -(c["frac_bits"] + 1) * (1 + 1e-9)
    assert data["m1_split_worst_error"] < 1e-8
    feas = data["feasibility"]
    assert feas["peak_abs_u"]["rose_t0_150s"] > 1.0  # docs/paper-errata.md, erratum 18: beyond 12 V
    assert feas["peak_abs_u"]["astroid_t0_150s"] > 1.0


def test_format_choice_is_the_largest_that_fits():
    from omnitrack.design.fixedpoint import FRAC_MAX, choose_frac

    for peak in (1e-311, 3.7e-9, 2.0**-20, 0.4857, 0.75, 1.0, 4.11, 2.0**23, 9.2e7, 1e300):
        f = choose_frac(peak)
        assert f == FRAC_MAX or peak * 2.0 ** (f + 1) > 2.0**30
        assert peak * 2.0**f <= 2.0**30


def test_gamma_defaults_to_one(tmp_path, paper_text):
    from omnitrack.design.robot import load_robot

    robot = tmp_path / "no_gamma.toml"
    robot.write_text(
        "\n".join(ln for ln in paper_text.splitlines() if not ln.startswith("gamma ="))
    )
    assert load_robot(robot).gamma == 1.0
