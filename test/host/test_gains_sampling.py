"""`omnitrack gains build|check` refuse a design the control period cannot follow, warn when it
follows only loosely, and report the sampled loop; the figures are recomputed here from the
robot file alone (Riccati from the Hamiltonian, discretisation by the matrix exponential)."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from host_support import ROOT
from omnitrack.cli import main
from omnitrack.design.robot import load_robot
from test_synthesis import hamiltonian_solution

PAPER_TEXT = (ROOT / "gains" / "paper_robot.toml").read_text()
R_LINE = "r_weight = [1.24, 1.24, 0.84]"
SHIPPED = sorted((ROOT / "gains").glob("*.toml"))
# The rule's limits on |p|T, restated here so that a change to them is a change to this test.
WARN_PT, REFUSE_PT = 0.5, 1.0


def robot_text(scale):
    """The paper robot with R multiplied by scale."""
    assert R_LINE in PAPER_TEXT
    return PAPER_TEXT.replace(
        R_LINE, f"r_weight = [{1.24 * scale!r}, {1.24 * scale!r}, {0.84 * scale!r}]"
    )


def write_robot(tmp_path, scale, name="scaled.toml"):
    path = tmp_path / name
    path.write_text(robot_text(scale))
    return path


def hinf_hamiltonian_solution(robot, gamma):
    """X of the textbook design's Riccati equation at its reported gamma, from the stable
    subspace of its Hamiltonian: A^T X + X A + X B1 (gamma^-2 I - R^-1) B1^T X + Q = 0."""
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.diag(robot.kp), -np.diag(robot.kd)]])
    B1 = np.vstack([np.zeros((3, 3)), -np.eye(3)])
    S = B1 @ (np.eye(3) / gamma**2 - np.linalg.inv(robot.R)) @ B1.T
    w, v = np.linalg.eig(np.block([[A, S], [-robot.Q, -A.T]]))
    stable = v[:, w.real < 0]
    return np.real(stable[6:] @ np.linalg.inv(stable[:6]))


def independent(robot, gamma=None):
    """(continuous poles, spectral radius of the delayed sampled loop, decay of its slowest-
    following mode), from the robot file alone (and, for the textbook design, the gamma its
    report gives).

    The error chi = [e; e_dot] of the nominal model under the firmware's law is a double
    integrator driven by -u, u = (K_P, K_D) chi + K_H chi. Sampled with a zero-order hold, the
    command computed from chi_k applied one period later: chi_{k+1} = Ad chi_k + Bd K chi_{k-1},
    on the state [chi_k; chi_{k-1}].
    """
    if robot.design == "paper":
        P = hamiltonian_solution(robot)
    else:
        P = hinf_hamiltonian_solution(robot, gamma)
    k_h = -np.linalg.inv(robot.R) @ np.hstack([np.zeros((3, 3)), -np.eye(3)]) @ P
    K = np.hstack([np.diag(robot.kp), np.diag(robot.kd)]) + k_h
    A0 = np.zeros((6, 6))
    A0[:3, 3:] = np.eye(3)
    B = np.vstack([np.zeros((3, 3)), -np.eye(3)])
    poles = np.linalg.eigvals(A0 + B @ K)
    T = robot.control_period_s
    aug = np.zeros((9, 9))
    aug[:6, :6], aug[:6, 6:] = A0, B
    phi = scipy.linalg.expm(aug * T)
    Ad, Bd = phi[:6, :6], phi[:6, 6:]
    loop = np.block([[Ad, Bd @ K], [np.eye(6), np.zeros((6, 6))]])
    z = np.linalg.eigvals(loop)
    z = z[np.argsort(-np.abs(z))][:9]  # Bd K has rank 3: the other three are zeros
    rho = float(np.abs(z).max())
    # each e^{pT} with its nearest sampled pole; decay relative to the designed one
    target = np.exp(poles * T)
    _, col = scipy.optimize.linear_sum_assignment(np.abs(target[:, None] - z[None, :]))
    decay = np.log(np.abs(z[col])) / (poles.real * T)
    return poles, rho, float(decay.min())


def fastest_pt(robot):
    poles, _, _ = independent(robot)
    return float(np.abs(poles).max() * robot.control_period_s)


def scale_for(pt, tmp_path):
    """The R scale at which the fastest continuous pole has |p|T = pt."""
    f = lambda ls: fastest_pt(load_robot(write_robot(tmp_path, 10.0**ls, "probe.toml"))) - pt  # noqa: E731
    return 10.0 ** scipy.optimize.brentq(f, -9.0, 0.0, xtol=1e-12)


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_r_over_1e8_is_refused_in_one_line_writing_nothing(tmp_path):
    robot = write_robot(tmp_path, 1e-8)
    poles, rho, _ = independent(load_robot(robot))
    assert rho > 1  # the physics: this design cannot run at 1 kHz
    header, report = tmp_path / "g.h", tmp_path / "r.json"
    res = run("gains", "build", robot, "-o", header, "--report", report)
    assert res.returncode == 2, res.stderr
    assert res.stdout == "" and "Traceback" not in res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {robot}: ")
    assert "unstable" in lines[0] and "raise R or the control rate" in lines[0]
    # the figures it names are the physics
    pole = float(re.search(r"pole, (-?[\d.]+) 1/s", lines[0]).group(1))
    assert pole == pytest.approx(poles.real[np.argmax(np.abs(poles))], rel=1e-3)
    assert pole == pytest.approx(-8092, abs=1)
    named_rho = float(re.search(r"spectral radius ([\d.]+)", lines[0]).group(1))
    assert named_rho == pytest.approx(rho, rel=1e-3)
    assert f"|p|T <= {REFUSE_PT:g} at T = 1 ms" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == [robot.name]
    # `gains check` applies the same rule, to any header
    res = run("gains", "check", robot, ROOT / "gains" / "paper_robot_gains.h")
    assert res.returncode == 2 and res.stderr.splitlines() == lines


@pytest.mark.parametrize("scale", [1e-7, 6.5e-7])
def test_every_unstable_sampled_loop_is_refused(tmp_path, scale):
    robot = write_robot(tmp_path, scale)
    _, rho, _ = independent(load_robot(robot))
    assert rho > 1
    assert main(["gains", "build", str(robot), "-o", str(tmp_path / "g.h")]) == 2
    assert not (tmp_path / "g.h").exists()


@pytest.mark.parametrize("robot", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_designs_build_and_check_silently_as_before(robot, tmp_path):
    rel = robot.relative_to(ROOT)
    committed = robot.with_name(robot.stem + "_gains.h")
    header, report = tmp_path / committed.name, tmp_path / "r.json"
    res = run("gains", "build", rel, "-o", header, "--report", report, "--quiet")
    assert res.returncode == 0 and res.stderr == "" and res.stdout == ""
    assert header.read_bytes() == committed.read_bytes()
    res = run("gains", "check", rel, committed.relative_to(ROOT))
    assert res.returncode == 0 and res.stderr == ""
    full = json.loads(report.read_text())
    data = full["sampling"]
    poles, rho, decay = independent(load_robot(robot), full["gamma"])
    assert data["fastest_pole_times_period"] < WARN_PT and rho < 1 and decay >= 0.99
    assert data["warning"] is None


@pytest.mark.parametrize("robot", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_reported_figures_equal_an_independent_computation(robot, tmp_path):
    report = tmp_path / "r.json"
    assert main(["gains", "build", str(robot), "-o", str(tmp_path / "g.h"), "--report",
                 str(report), "--quiet"]) == 0  # fmt: skip
    full = json.loads(report.read_text())
    data = full["sampling"]
    poles, rho, decay = independent(load_robot(robot), full["gamma"])
    assert data["sampled_spectral_radius"] == pytest.approx(rho, rel=1e-9)
    reported = np.array([complex(*p) for p in data["continuous_poles"]])
    cost = np.abs(reported[:, None] - poles[None, :])
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    assert cost[rows, cols].max() <= 1e-7 * np.abs(poles).max()
    assert data["fastest_pole_times_period"] == pytest.approx(
        np.abs(poles).max() * data["control_period_s"], rel=1e-7
    )
    assert min(r for r in data["decay_ratio"] if r is not None) == pytest.approx(decay, rel=1e-6)
    assert len(data["sampled_poles"]) == 9


@pytest.mark.parametrize("scale", [1e-5, 2e-6, 1e-6, 7e-7])
def test_reported_spectral_radius_across_the_r_family(tmp_path, scale):
    robot = write_robot(tmp_path, scale)
    report = tmp_path / "r.json"
    main(["gains", "build", str(robot), "-o", str(tmp_path / "g.h"), "--report", str(report)])
    _, rho, _ = independent(load_robot(robot))
    assert json.loads(report.read_text())["sampling"]["sampled_spectral_radius"] == pytest.approx(
        rho, rel=1e-9
    )


def test_the_delayed_loop_is_lost_where_a_first_order_mode_is(tmp_path):
    """Physics of the threshold: a mode x' = -|p| x under a one-period delay has sampled poles
    z^2 - z + |p|T = 0, on the unit circle at |p|T = 1. The design's fast modes are nearly that,
    so its sampled loop must be lost within a percent of |p|T = 1, where the rule refuses."""

    def rho_minus_one(ls):
        return independent(load_robot(write_robot(tmp_path, 10.0**ls, "probe.toml")))[1] - 1

    edge = 10.0 ** scipy.optimize.brentq(rho_minus_one, -7.0, -6.0, xtol=1e-12)
    pt = fastest_pt(load_robot(write_robot(tmp_path, edge, "edge.toml")))
    assert pt == pytest.approx(REFUSE_PT, rel=0.01)
    assert np.abs(np.roots([1, -1, 1.0])) == pytest.approx([1, 1])


def test_the_warning_band(tmp_path, capsys):
    robot = write_robot(tmp_path, 1e-6)  # |p|T = 0.81: stable, but far from e^{pT}
    poles, rho, decay = independent(load_robot(robot))
    assert rho < 1 and decay < 0.5
    assert WARN_PT < fastest_pt(load_robot(robot)) < REFUSE_PT
    header = tmp_path / "g.h"
    assert main(["gains", "build", str(robot), "-o", str(header), "--quiet"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"warning: {robot}: ")
    assert "decays at 24% of the designed rate" in err[0] and "stable" in err[0]
    assert header.exists()
    assert main(["gains", "check", str(robot), str(header)]) == 0
    out = capsys.readouterr()
    assert out.err.splitlines() == err and "matches" in out.out


@pytest.mark.parametrize(
    "pt, status, warned",
    [
        (WARN_PT * 0.98, 0, False),  # just inside the warning limit: silent
        (WARN_PT * 1.02, 0, True),  # just outside: warned
        (REFUSE_PT * 0.99, 0, True),  # just inside the refusal limit: built, with a warning
        (REFUSE_PT * 1.01, 2, False),  # just outside: refused
    ],
)
def test_each_limit_can_pass_and_fail(tmp_path, capsys, pt, status, warned):
    robot = write_robot(tmp_path, scale_for(pt, tmp_path))
    assert fastest_pt(load_robot(robot)) == pytest.approx(pt, rel=1e-6)
    _, rho, _ = independent(load_robot(robot))
    assert (rho < 1) == (status == 0)
    header = tmp_path / "g.h"
    capsys.readouterr()
    assert main(["gains", "build", str(robot), "-o", str(header), "--quiet"]) == status
    err = capsys.readouterr().err.splitlines()
    assert header.exists() == (status == 0)
    assert len(err) == (1 if warned or status else 0)
    assert all(line.startswith("warning: " if warned else "error: ") for line in err)


def test_a_slower_control_rate_refuses_the_paper_design(tmp_path):
    """The same rule for another period: the paper's poles (|p| = 2.07 1/s) at 1 Hz."""
    robot = tmp_path / "slow.toml"
    robot.write_text(PAPER_TEXT.replace("control_period_s = 0.001", "control_period_s = 1.0"))
    _, rho, _ = independent(load_robot(robot))
    assert rho > 1
    res = run("gains", "build", robot, "-o", tmp_path / "g.h")
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1
    assert "at T = 1000 ms" in res.stderr and "at 1 Hz" in res.stderr
