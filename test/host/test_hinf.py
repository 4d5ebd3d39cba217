"""The textbook H-infinity state feedback (omnitrack.design.hinf): its gamma* found two ways, its
closed loop measured independently (a frequency sweep, a time-domain run), and its robot file
through the same gains pipeline as the paper's."""

import numpy as np
import pytest
import scipy.optimize
import scipy.signal

from host_support import PAPER_ROBOT, ROOT
from omnitrack.cli import main
from omnitrack.design import control, gains, header, hinf
from omnitrack.design.robot import load_robot
from omnitrack.design.synthesis import error_dynamics, synthesise
from omnitrack.errors import InputError

HINF_ROBOT = ROOT / "gains" / "paper_robot_hinf.toml"
HINF_HEADER = ROOT / "gains" / "paper_robot_hinf_gains.h"


@pytest.fixture(scope="module")
def robot():
    return load_robot(HINF_ROBOT)


@pytest.fixture(scope="module")
def design(robot):
    return synthesise(robot)


@pytest.fixture(scope="module")
def paper():
    robot = load_robot(PAPER_ROBOT)
    return robot, synthesise(robot)


def sweep_norm(robot, K):
    """max over omega of the largest singular value of C (j omega I - A)^-1 B + D, from a log
    grid refined around its peak: an H-infinity norm that shares no code with linfnorm."""
    sys = hinf.closed_loop(robot, K)
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))

    def gain(log_w):
        g = c @ np.linalg.solve(1j * 10**log_w * np.eye(6) - a, b) + d
        return np.linalg.svd(g, compute_uv=False)[0]

    grid = np.linspace(-4, 4, 4001)
    gains_on_grid = [gain(x) for x in grid]
    peak = int(np.argmax(gains_on_grid))
    lo, hi = grid[max(peak - 1, 0)], grid[min(peak + 1, len(grid) - 1)]
    best = scipy.optimize.minimize_scalar(
        lambda x: -gain(x), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12}
    )
    return max(-best.fun, gains_on_grid[peak]), 10**best.x


def test_gamma_star_of_riccati_bisection_and_slycot_iteration_agree(robot):
    by_riccati = hinf.gamma_star_riccati(robot)
    by_slycot = hinf.gamma_star_slycot(robot)
    assert abs(by_riccati - by_slycot) <= hinf.GAMMA_AGREEMENT * by_riccati
    # each method, on its own, refuses just below the other's gamma* and achieves just above it
    plant = hinf.measured_plant(robot)
    for g in (by_riccati, by_slycot):
        assert hinf.riccati_solution(robot, g * (1 - 1e-5)) is None
        assert not hinf.slycot_achieves(plant, g * (1 - 1e-5))
        assert hinf.riccati_solution(robot, g * (1 + 1e-5)) is not None
        assert hinf.slycot_achieves(plant, g * (1 + 1e-5))


def test_design_reports_gamma_star_and_its_rounded_margin(robot, design):
    assert design.kind == "hinf"
    assert design.gamma_star == pytest.approx(hinf.gamma_star_riccati(robot), rel=1e-6)
    assert design.gamma_star * (1 + hinf.GAMMA_MARGIN) <= design.gamma
    assert design.gamma <= design.gamma_star * (1 + 2 * hinf.GAMMA_MARGIN)
    assert design.gamma == float(f"{design.gamma:.{hinf.GAMMA_DIGITS}g}")


def test_closed_loop_is_hurwitz_and_its_norm_within_gamma(robot, design):
    A, B1 = error_dynamics(robot)
    assert np.linalg.eigvals(A + B1 @ design.K_H).real.max() < 0
    norm, _ = sweep_norm(robot, design.K_H)
    # no stabilising feedback beats gamma*, and this one is within the design margin of it
    assert design.gamma_star * (1 - 1e-9) <= norm <= design.gamma_star * (1 + hinf.GAMMA_MARGIN)
    assert norm <= design.gamma


def test_linfnorm_matches_the_frequency_sweep(robot, design, paper):
    paper_robot, paper_design = paper
    for r, K in ((robot, design.K_H), (paper_robot, paper_design.K_H), (robot, np.zeros((3, 6)))):
        norm, omega = hinf.hinf_norm(r, K)
        swept, swept_omega = sweep_norm(r, K)
        assert norm == pytest.approx(swept, rel=1e-7)
        assert omega == pytest.approx(swept_omega, rel=1e-2)


def test_textbook_design_norm_is_below_the_papers(robot, design, paper):
    paper_robot, paper_design = paper
    # the same error system and weights: only the robot's name and design differ
    np.testing.assert_array_equal(paper_robot.Q, robot.Q)
    np.testing.assert_array_equal(paper_robot.R, robot.R)
    ours, _ = sweep_norm(robot, design.K_H)
    theirs, _ = sweep_norm(paper_robot, paper_design.K_H)
    open_loop, _ = sweep_norm(robot, np.zeros((3, 6)))
    assert ours < theirs < open_loop
    assert ours < 0.95 * theirs


def test_no_nearby_static_feedback_beats_gamma_star(robot, design, paper):
    """Random stabilising gains around the design, the paper's and zero: none has a norm below
    gamma*, which is an infimum over every stabilising feedback."""
    A, B1 = error_dynamics(robot)
    rng = np.random.default_rng(13)
    centres = [design.K_H, paper[1].K_H, np.zeros((3, 6))]
    tried = 0
    for scale in (1e-3, 1e-2, 1e-1, 1.0):
        for centre in centres:
            for _ in range(20):
                K = centre + scale * rng.standard_normal((3, 6))
                if np.linalg.eigvals(A + B1 @ K).real.max() >= 0:
                    continue
                tried += 1
                assert hinf.hinf_norm(robot, K)[0] >= design.gamma_star * (1 - 1e-9)
    assert tried > 150


def test_l2_gain_in_the_time_domain(robot, design):
    """The closed loop driven by the worst sinusoid: the ratio of output to input RMS over whole
    periods once the transient has died is the norm, as a simulation measures it."""
    sys = hinf.closed_loop(robot, design.K_H)
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    norm, omega = hinf.hinf_norm(robot, design.K_H)
    g = c @ np.linalg.solve(1j * omega * np.eye(6) - a, b) + d
    _, _, vh = np.linalg.svd(g)
    v = vh[0].conj()  # the input direction of the peak gain, with its phases
    period = 2 * np.pi / omega
    t = np.linspace(0, 40 * period, 40 * 2000 + 1)
    u = np.real(np.outer(np.exp(1j * omega * t), v))
    _, y, _ = scipy.signal.lsim((a, b, c, d), u, t)
    tail = t >= 20 * period
    ratio = np.sqrt(np.sum(y[tail] ** 2) / np.sum(u[tail] ** 2))
    assert ratio == pytest.approx(norm, rel=1e-3)
    assert ratio <= design.gamma


def test_riccati_solution_matches_hamiltonian_subspace(robot, design):
    X = hinf.riccati_solution(robot, design.gamma)
    np.testing.assert_allclose(design.P, X, rtol=1e-8, atol=1e-10)
    assert hinf.riccati_residual(robot, design.gamma, design.P) <= 1e-12
    K = -np.linalg.inv(robot.R) @ error_dynamics(robot)[1].T @ X
    np.testing.assert_allclose(design.K_H, K, rtol=1e-8, atol=1e-10)


def test_variant_passes_the_fixed_point_checks_and_matches_its_header(robot):
    gs = gains.build(robot)
    assert gs.sampled.refusal is None and gs.sampled.warning is None
    assert gs.sampled.spectral_radius < 1
    kh = next(c for c in gs.constants if c.name == "KH")
    assert np.abs(kh.error).max() <= 2.0 ** -(kh.frac + 1)
    # the gain the firmware holds still meets the bound
    assert hinf.hinf_norm(robot, kh.quantised)[0] <= gs.design.gamma
    assert all(c.passed for c in gs.design.checks)
    assert header.generate(gs) == HINF_HEADER.read_text()


def test_double_precision_controller_uses_the_files_design(robot, design, paper):
    """The tests' reference control law takes its K_H from the robot file's design."""
    x, v = [0.1, -0.2, 0.05], [0.0, 0.1, -0.1]
    xd, vd, ad = [0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.0, 0.0]
    _, u_h = control.reference_u(robot, x, v, xd, vd, ad, robust=True)
    _, ours = control.reference_u(robot, x, v, xd, vd, ad, robust=True, k_h=design.K_H)
    _, theirs = control.reference_u(robot, x, v, xd, vd, ad, robust=True, k_h=paper[1].K_H)
    np.testing.assert_array_equal(u_h, ours)
    assert np.abs(u_h - theirs).max() > 1e-3


HOSTILE = [
    # (id, substitution on the textbook robot file, what the one line names)
    (
        "huge-q",
        (
            "q_weight = [1.57, 1.57, 1.23, 1.13, 1.13, 1.10]",
            "q_weight = [1e11, 1e11, 1e11, 1e11, 1e11, 1e11]",
        ),
        "gamma* of Riccati bisection and slycot gamma-iteration agree",
    ),
    (
        # beyond the weights' range (design/ranges.py), before any search
        "huge-r",
        ("r_weight = [1.24, 1.24, 0.84]", "r_weight = [1e300, 1e300, 1e300]"),
        "controller.r_weight: must lie in",
    ),
    (
        "tiny-r",
        ("r_weight = [1.24, 1.24, 0.84]", "r_weight = [1e-8, 1e-8, 1e-8]"),
        "gamma* of Riccati bisection and slycot gamma-iteration agree",
    ),
]


@pytest.mark.parametrize("case", HOSTILE, ids=[c[0] for c in HOSTILE])
def test_a_design_the_searches_cannot_settle_is_refused_in_one_line(case, tmp_path, capsys):
    _, (old, new), text = case
    source = HINF_ROBOT.read_text()
    assert old in source
    robot = tmp_path / "bad.toml"
    robot.write_text(source.replace(old, new))
    assert main(["gains", "build", str(robot), "-o", str(tmp_path / "g.h")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert (
        len(lines) == 1 and lines[0].startswith(f"error: {robot}: controller") and text in lines[0]
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


@pytest.mark.parametrize("method", ["riccati", "slycot"])
def test_a_search_that_reaches_no_gamma_is_refused_in_one_line(method, monkeypatch, capsys):
    # No robot file within the ranges is known to get here (the bound is above the norm
    # without U_H): the searches are made to find nothing, to see the refusal itself.
    if method == "riccati":
        monkeypatch.setattr(hinf, "riccati_solution", lambda robot, gamma: None)
    else:
        monkeypatch.setattr(hinf, "slycot_achieves", lambda plant, gamma: False)
    robot = load_robot(HINF_ROBOT)
    name = "Riccati bisection" if method == "riccati" else "slycot"
    with pytest.raises(InputError) as info:
        hinf.synthesise(robot)
    text = str(info.value)
    assert text.startswith(f"{robot.path}: controller: the H-infinity design failed: {name}")
    assert f"reaches no gamma up to {hinf.upper_bound(robot):.6g}" in text
    assert "\n" not in text
