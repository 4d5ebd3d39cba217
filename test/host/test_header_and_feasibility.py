"""The header's constants decode to the double-precision model; feasibility from Eq. (11)
directly."""

import re

import numpy as np
import pytest

from host_support import PAPER_HEADER, PAPER_ROBOT
from omnitrack.design import feasibility, model, trajectories
from omnitrack.design.robot import load_robot
from test_synthesis import hamiltonian_solution


def parse_header(text):
    """Returns {name: real value array} decoded from the raw integers and their _FRAC macros."""
    fracs = {m[1]: int(m[2]) for m in re.finditer(r"#define OT_(\w+)_FRAC (\d+)", text)}
    values = {}
    for m in re.finditer(
        r"static const int32_t OT_(\w+)((?:\[\d+\])*) = (\{.*?\};|-?\d+;)", text, re.S
    ):
        name, dims = m[1], [int(d) for d in re.findall(r"\[(\d+)\]", m[2])]
        body = re.sub(r"/\*.*?\*/", "", m[3])
        raw = np.array([int(v) for v in re.findall(r"-?\d+", body)], dtype=float)
        values[name] = (raw / 2.0 ** fracs[name]).reshape(dims or ())
    return values


@pytest.fixture(scope="module")
def robot():
    return load_robot(PAPER_ROBOT)


def test_header_constants_decode_to_model(robot):
    c = parse_header(PAPER_HEADER.read_text())
    lsb = lambda name: 2.0 ** -int(re.search(rf"OT_{name}_FRAC (\d+)", PAPER_HEADER.read_text())[1])  # noqa: E731
    P = hamiltonian_solution(robot)
    k_h = np.linalg.inv(robot.R) @ P[3:, :]  # -R^-1 B1^T P with B1 = [0; -I]
    np.testing.assert_allclose(c["KH"], k_h, atol=lsb("KH"))
    np.testing.assert_allclose(c["KP"], robot.kp, atol=lsb("KP"))
    np.testing.assert_allclose(c["KD"], robot.kd, atol=lsb("KD"))
    for theta in np.linspace(-np.pi, np.pi, 37):
        np.testing.assert_allclose(
            c["M1"] @ model.rz(-theta), model.m1(robot, theta), atol=4 * lsb("M1")
        )
        v = np.array([0.7, -1.1, 2.3])
        m2_split = c["M2V"] @ model.rz(-theta) @ v + c["M2W"] * v[2] ** 2
        np.testing.assert_allclose(m2_split, model.m2(robot, theta, v[2]) @ v, atol=1e-7)
        np.testing.assert_allclose(
            c["KIN"] @ model.rz(-theta),
            model.kc_t(theta, robot.wheel_distance_m),
            atol=4 * lsb("KIN"),
        )
    np.testing.assert_allclose(c["KIN_INV"] @ c["KIN"], np.eye(3), atol=1e-8)
    circumference = 2 * np.pi * robot.wheel_radius_m
    assert c["WHEEL_M_PER_COUNT"] * robot.encoder_counts_per_rev == pytest.approx(
        circumference, rel=1e-8
    )


def direct_peak(robot, name, t0, n=6001):
    """Peak |M~1 Xdd + M~2 Xdot| with M~1, M~2 evaluated from Eq. (11) at every sample."""
    duration = trajectories.CIRCLE_DURATION_S if name == "circle" else t0
    X, V, A = trajectories.evaluate(name, np.linspace(0, duration, n), t0)
    return max(
        np.abs(model.m1(robot, x[2]) @ a + model.m2(robot, x[2], v[2]) @ v).max()
        for x, v, a in zip(X, V, A)
    )


@pytest.mark.parametrize("name", ["rose", "astroid", "circle"])
def test_peak_u_matches_direct_evaluation(robot, name):
    assert feasibility.peak_u(robot, name, 150.0) == pytest.approx(
        direct_peak(robot, name, 150.0), rel=2e-3
    )


@pytest.mark.parametrize("name", ["rose", "astroid"])
def test_shortest_t0_is_the_boundary(robot, name):
    t0 = feasibility.shortest_t0(robot, name)
    assert direct_peak(robot, name, t0) <= 0.8 * (1 + 1e-3)
    assert direct_peak(robot, name, t0 - 0.2) > 0.8
