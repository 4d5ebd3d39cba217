"""Theorem 1's inequality (docs/theorem1.md) on systems whose answer is known without the scorer:
the closed-loop error system (21)-(22) integrated by scipy, and the nominal model of Eq. (11)
driven with a known delta."""

import math

import numpy as np
import pytest
from reference_scorer import Step
from scipy.integrate import solve_ivp

from log_support import ROOT
from omnitrack.design import model
from omnitrack.design.robot import load_robot
from omnitrack.design.synthesis import error_dynamics, synthesise
from omnitrack.hil.scenario import design_of
from omnitrack.logs import theorem1
from omnitrack.messages import lcmtypes

PAPER_ROBOT = ROOT / "gains" / "paper_robot.toml"
H = 1e-3  # the control period the samples are taken at
T = 8.0
GAMMA = 0.6  # not 1, so that gamma^2 and 1/gamma^2 differ (2 R^-1 - gamma^2 I > 0 still)


@pytest.fixture(scope="module")
def design():
    robot = load_robot(PAPER_ROBOT).replace(gamma=GAMMA)
    syn = synthesise(robot)
    A, B1 = error_dynamics(robot)
    return robot, syn.P, A, B1, syn.K_H


def open_loop_delta(t):
    """A smooth disturbance, in m/s^2, m/s^2, rad/s^2."""
    return np.array([0.3 * math.sin(1.1 * t), -0.2 * math.cos(0.7 * t), 0.5 * math.sin(2.3 * t)])


def closed_loop(design, chi0, delta=None):
    """chi of Eq. (21) under U_H = M~1 K_H chi (so B2 U_H = B1 K_H chi), with the integrals of
    chi^T Q chi, |delta|^2, |chi|^2, the square |gamma w - delta/gamma|^2 (w = B1^T P chi) and
    v^T R v (v = K_H chi) as extra states. delta None: the worst case, gamma^2 w."""
    robot, P, A, B1, K_H = design
    g, Q, R = robot.gamma, robot.Q, robot.R
    a_cl = A + B1 @ K_H

    def rhs(t, z):
        chi = z[:6]
        w = B1.T @ P @ chi
        d = g**2 * w if delta is None else delta(t)
        v = K_H @ chi
        sq = g * w - d / g
        return np.concatenate(
            [a_cl @ chi + B1 @ d, [chi @ Q @ chi, d @ d, chi @ chi, sq @ sq, v @ R @ v]]
        )

    ts = np.arange(0, round(T / H) + 1) * H
    sol = solve_ivp(
        rhs, (0, T), np.concatenate([chi0, np.zeros(5)]), t_eval=ts, rtol=1e-11, atol=1e-13
    )
    assert sol.success
    return sol.t, sol.y.T


CHI0 = np.array([0.4, -0.3, 0.5, 0.1, 0.0, -0.2])


def ends(design, z):
    P = design[1]
    v0, vt = CHI0 @ P @ CHI0, z[-1, :6] @ P @ z[-1, :6]
    int_q, int_d, int_chi, square, effort = z[-1, 6:]
    return v0, vt, int_q, int_d, int_chi, square, effort


def test_the_energy_balance_closes_and_gives_the_bound(design):
    """V(T) + int chi^T Q chi + int |gamma w - delta/gamma|^2 = V(0) + gamma^-2 int |delta|^2:
    the identity behind Eq. (25) for Eq. (23) as printed and the stable sign convention."""
    _, z = closed_loop(design, CHI0, open_loop_delta)
    v0, vt, int_q, int_d, int_chi, square, _ = ends(design, z)
    rhs = v0 + int_d / GAMMA**2
    assert vt + int_q + square == pytest.approx(rhs, rel=1e-8)
    assert square > 0.01 * rhs  # the square is what the bound gives away
    assert vt + int_q < rhs  # the inequality omnitrack evaluates
    assert int_chi <= int_q  # Q - I >= 0 (Eq. 24): Eq. (25)'s left side is below it


def test_sampled_evaluation_matches_the_integrals(design):
    robot, P = design[0], design[1]
    t, z = closed_loop(design, CHI0, open_loop_delta)
    delta = np.array([open_loop_delta(tk) for tk in t[:-1]])
    got = theorem1.evaluate(P, robot.Q, GAMMA, z[:-1, :6], delta, H, chi_end=z[-1, :6])
    v0, vt, int_q, int_d, *_ = ends(design, z)
    assert got["v0"] == pytest.approx(v0, rel=1e-12)
    assert got["vT"] == pytest.approx(vt, rel=1e-12)
    # left Riemann sums at 1 ms: first order in h
    assert got["lhs"] == pytest.approx(vt + int_q, rel=1e-3)
    assert got["rhs"] == pytest.approx(v0 + int_d / GAMMA**2, rel=1e-3)


def test_the_worst_disturbance_meets_the_bound_and_refutes_the_other_forms(design):
    """delta = gamma^2 B1^T P chi zeroes the square: the bound is met with equality. Then a
    gamma^2 in front of int |delta|^2, or the effort term A3 adds, would be false (gamma < 1)."""
    robot, P = design[0], design[1]
    t, z = closed_loop(design, CHI0)
    v0, vt, int_q, int_d, _, square, effort = ends(design, z)
    assert square == pytest.approx(0, abs=1e-10)
    assert vt + int_q == pytest.approx(v0 + int_d / GAMMA**2, rel=1e-8)
    assert vt + int_q > v0 + GAMMA**2 * int_d  # the gamma^2 form fails
    assert vt + int_q + effort > v0 + int_d / GAMMA**2  # so does A3's effort term
    # sampled, the evaluation sits on the boundary within the sums' first-order error
    w = z[:, :6] @ P @ design[3]
    got = theorem1.evaluate(P, robot.Q, GAMMA, z[:-1, :6], GAMMA**2 * w[:-1], H, z[-1, :6])
    assert got["lhs"] == pytest.approx(got["rhs"], rel=2e-3)


def nominal_run(robot, steps, delta_true):
    """The nominal model of Eq. (11), evaluated directly by model.m1 and model.m2, plus a known
    delta(t), by RK4 with 20 sub-steps a period. The command, held over each period, is the
    model's feedforward from the period's first state for a gentle acceleration, as the
    firmware's would be. Returns x, v (steps + 1 samples) and the command of each period."""
    x, v = np.array([1.0, -0.5, 0.3]), np.array([0.05, -0.02, 0.1])
    xs, vs, duty = [x], [v], []

    def accel(t, x, v, u):
        m1, m2 = model.m1(robot, x[2]), model.m2(robot, x[2], v[2])
        return np.linalg.solve(m1, u - m2 @ v) + delta_true(t)

    sub = 20
    dt = H / sub
    for k in range(steps):
        a_ref = np.array([0.2 * math.sin(3 * k * H), 0.1, -0.3 * math.cos(2 * k * H)])
        u = model.m1(robot, x[2]) @ a_ref + model.m2(robot, x[2], v[2]) @ v
        duty.append(u)
        for j in range(sub):
            t = k * H + j * dt
            k1x, k1v = v, accel(t, x, v, u)
            k2x, k2v = v + dt / 2 * k1v, accel(t + dt / 2, x + dt / 2 * k1x, v + dt / 2 * k1v, u)
            k3x, k3v = v + dt / 2 * k2v, accel(t + dt / 2, x + dt / 2 * k2x, v + dt / 2 * k2v, u)
            k4x, k4v = v + dt * k3v, accel(t + dt, x + dt * k3x, v + dt * k3v, u)
            x = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        xs.append(x)
        vs.append(v)
    return np.array(xs), np.array(vs), np.array(duty)


def test_delta_is_rebuilt_from_the_true_state_and_the_nominal_model():
    robot = load_robot(PAPER_ROBOT)
    # The midpoint rule is second order in h; the nominal model's fastest mode (rotation,
    # about 124 s^-1) sets its constant: within (lambda h)^2 / 4 of the acceleration.
    fastest = np.abs(np.linalg.eigvals(np.linalg.solve(model.m1(robot, 0), model.m2(robot, 0, 0))))
    factor = (fastest.max() * H) ** 2 / 4

    def delta_true(t):
        return np.array([0.2 * math.sin(5 * t), 0.1 + 0.05 * t, -0.3 * math.cos(4 * t)])

    for delta in (delta_true, lambda t: np.zeros(3)):
        x, v, duty = nominal_run(robot, 300, delta)
        nominal = theorem1.NominalModel(robot)
        got = theorem1.delta_of(nominal, x[:-1], v[:-1], x[1:], v[1:], duty, H)
        # each period's mean of delta: its midpoint value, to second order in h
        want = np.array([delta((k + 0.5) * H) for k in range(len(duty))])
        scale = np.abs(np.diff(v, axis=0) / H).max()
        assert np.abs(got - want).max() <= factor * scale
        assert np.abs(got - want).max() < 1e-3


def _steps(types, x_d, v_d, x, v, duty, u):
    """Step objects as RunLog yields them, from arrays of n steps (x, v have n + 1 rows)."""
    out = []
    for k in range(len(x_d)):
        tel, pl = types.telemetry_t(), types.plant_state_t()
        tel.seq = pl.seq = k
        tel.x_d, tel.v_d, tel.duty, tel.u = (list(map(float, a[k])) for a in (x_d, v_d, duty, u))
        pl.x, pl.v = list(map(float, x[k])), list(map(float, v[k]))
        out.append(Step(k, tel, pl, 0, tel.encode(), pl.encode()))
    final = types.plant_state_t()
    final.seq, final.x, final.v = len(x_d), list(map(float, x[-1])), list(map(float, v[-1]))
    return out, final


@pytest.fixture
def stream_case():
    robot = load_robot(PAPER_ROBOT)
    types = lcmtypes.load()
    n = 1000
    t = np.arange(n + 1) * H
    x = np.stack([np.cos(t), np.sin(t), 0.2 * t + 3.0], axis=1)  # theta past pi: wrapped
    v = np.stack([-np.sin(t), np.cos(t), 0.2 + 0 * t], axis=1)
    x_d = x[:-1] + [0.05, -0.02, 2 * math.pi + 0.01]  # a whole turn off: wrapped away
    v_d = v[:-1] + [0.01, 0.0, -0.02]
    duty = np.stack([0.3 * np.sin(3 * t[:-1]), 0.2 + 0 * t[:-1], -0.1 * np.cos(t[:-1])], 1)
    u = duty * 1.5
    return robot, types, (x_d, v_d, x, v, duty, u)


def test_the_steps_score_as_the_arrays_do_whatever_the_blocks(stream_case, monkeypatch):
    robot, types, (x_d, v_d, x, v, duty, u) = stream_case
    steps, final = _steps(types, x_d, v_d, x, v, duty, u)
    nominal = theorem1.NominalModel(robot)
    chi = theorem1.chi_of(x_d, v_d, x[:-1], v[:-1])
    assert np.abs(chi[:, :3]).max() < 0.06  # the whole turn in theta was wrapped away
    delta = theorem1.delta_of(nominal, x[:-1], v[:-1], x[1:], v[1:], duty, H)
    P = synthesise(robot).P
    want = theorem1.evaluate(P, robot.Q, robot.gamma, chi, delta, H)
    for block in (7, 1000, 4096):
        monkeypatch.setattr(theorem1, "BLOCK", block)
        bound = theorem1.Theorem1(robot, H, "robust", types)
        for s in steps:
            bound.add(s)
        got = bound.result(final)
        # the same steps as arrays of records, as the scorer gives them: the same bits
        at_once = theorem1.Theorem1(robot, H, "robust", types)
        records = [
            np.frombuffer(b"".join(data), dtype=lcmtypes.record_dtype(cls))
            for data, cls in (
                ([s.telemetry_data for s in steps], types.telemetry_t),
                ([s.plant_data for s in steps], types.plant_state_t),
            )
        ]
        at_once.add_records(*records)
        assert at_once.result(final) == got
        assert got["why"] is None and got["applies"] and got["design"] == "paper_robot"
        for key in ("lhs", "rhs", "v0", "vT"):
            assert got[key] == pytest.approx(want[key], rel=1e-12), (block, key)
        assert got["holds"] == (got["lhs"] <= got["rhs"])
        assert got["int_delta_sq"] == pytest.approx(np.sum(delta**2) * H, rel=1e-12)
        assert got["max_delta"] == pytest.approx(np.sqrt((delta**2).sum(1)).max(), rel=1e-12)
        # the saturation deficit: M~1^-1 (duty - u), whose norm Rz(theta) keeps
        deficit = [np.linalg.solve(model.m1(robot, th), d) for th, d in zip(x[:-1, 2], duty - u)]
        assert got["int_saturation_sq"] == pytest.approx(np.sum(np.square(deficit)) * H, rel=1e-9)


def test_a_run_it_cannot_score_says_why(stream_case):
    robot, types, (x_d, v_d, x, v, duty, u) = stream_case
    steps, final = _steps(types, x_d, v_d, x, v, duty, u)

    def score(steps, final, controller="robust"):
        bound = theorem1.Theorem1(robot, H, controller, types)
        for s in steps:
            bound.add(s)
        return bound.result(final)

    nonrobust = score(steps, final, "nonrobust")
    assert nonrobust["applies"] is False and nonrobust["lhs"] is not None
    assert "non-robust" in nonrobust["why"]
    gap = score(steps[:500] + steps[501:], final)
    assert gap["lhs"] is None and gap["holds"] is None and "missing" in gap["why"]
    late = score(steps[1:], final)
    assert late["lhs"] is None and "step 0" in late["why"]
    assert "no plant state" in score(steps, None)["why"]
    # the CAN link's telemetry leaves X_d and Xdot_d NaN on most steps
    nan_vd = v_d.copy()
    nan_vd[3] = math.nan
    steps_nan, final = _steps(types, x_d, nan_vd, x, v, duty, u)
    got = score(steps_nan, final)
    assert got["lhs"] is None and "on 1 of 1000 steps" in got["why"]
    assert set(got) == set(theorem1.KEYS)
    # a message with bytes past its end is read as the decoder read it
    padded = [
        Step(s.seq, s.telemetry, s.plant, 0, s.telemetry_data + b"\0", s.plant_data) for s in steps
    ]
    assert score(padded, final)["lhs"] == pytest.approx(score(steps, final)["lhs"], rel=1e-12)


def test_the_design_of_a_log_is_the_robot_file_its_scenario_names():
    robot, why = design_of("circle")
    assert why is None and robot.name == "paper_robot"
    for hostile in ("../gains/paper_robot", "/etc/passwd", "", ".hidden", "a/b", "x" * 200, 3):
        robot, why = design_of(hostile)
        assert robot is None and why
    robot, why = design_of("no-such-scenario")
    assert robot is None and "no-such-scenario" in why


def test_a_log_of_a_design_nobody_names_is_not_evaluated():
    """The logs layer reads no scenario file: without a design, or a way to find one, Theorem 1
    says so rather than guess."""
    from types import SimpleNamespace

    from omnitrack.logs import metrics

    info = SimpleNamespace(control_period_s=H, scenario="circle", controller="robust")
    bound, why = metrics._theorem1(info, None, lcmtypes.load())
    assert bound is None and why == metrics.NO_DESIGN
    bound, why = metrics._theorem1(info, None, lcmtypes.load(), design_of=design_of)
    assert why is None and bound.design.name == "paper_robot"


def test_a_log_whose_period_cannot_difference_is_not_evaluated():
    from types import SimpleNamespace

    from omnitrack.logs import metrics

    types = lcmtypes.load()
    for period in (0.0, -1e-3, math.nan, math.inf):
        info = SimpleNamespace(control_period_s=period, scenario="circle", controller="robust")
        bound, why = metrics._theorem1(info, None, types)
        assert bound is None and "control_period_s" in why
    info = SimpleNamespace(control_period_s=H, scenario="../circle", controller="robust")
    bound, why = metrics._theorem1(info, None, types, design_of=design_of)
    assert bound is None and "names no scenario file" in why


def test_the_textbook_design_is_not_scored_with_eq_23s_bound():
    from types import SimpleNamespace

    from omnitrack.logs import metrics

    hinf = load_robot(ROOT / "gains" / "paper_robot_hinf.toml")
    info = SimpleNamespace(control_period_s=H, scenario="circle", controller="robust")
    bound, why = metrics._theorem1(info, hinf, lcmtypes.load())
    assert bound is None and "hinf" in why and "Eq. (23)" in why
    bound, why = metrics._theorem1(info, None, lcmtypes.load(), design_unknown="not built")
    assert bound is None and why == "not built"


def test_the_design_s_p_is_cached_by_its_values_and_the_synthesis_code(tmp_path, monkeypatch):
    """riccati_p synthesises P once per design's values; then reads it back from the build's
    cache, bit for bit, without synthesising; another design's values, or a cache entry that is
    damaged, is synthesised again."""
    from omnitrack.design import synthesis
    from omnitrack.logs import theorem1 as t1

    monkeypatch.setattr(t1.builddir, "path", lambda *parts: tmp_path.joinpath(*parts))
    robot = load_robot(ROOT / "gains" / "paper_robot.toml")
    truth = synthesis.synthesise(robot).P.tolist()
    assert t1.riccati_p(robot) == truth
    entries = list((tmp_path / "cache" / "theorem1").glob("*.json"))
    assert len(entries) == 1

    def refuse(_):
        raise AssertionError("synthesised again")

    monkeypatch.setattr(synthesis, "synthesise", refuse)
    assert t1.riccati_p(robot) == truth  # from the cache
    heavier = robot.replace(mass_kg=robot.mass_kg + 1.0)
    with pytest.raises(AssertionError):
        t1.riccati_p(heavier)  # other values: another entry
    for damage in ("", "{", '{"P": [[1]]}', '{"P": "x"}', '{"Q": []}'):
        entries[0].write_text(damage)
        with pytest.raises(AssertionError):
            t1.riccati_p(robot)
