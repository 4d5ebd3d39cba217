"""Fixtures shared by the firmware comparisons: the paper robot and its synthesised K_H."""

import pytest

from fw_testlib import PAPER_ROBOT
from omnitrack.design.robot import load_robot
from omnitrack.design.synthesis import synthesise


@pytest.fixture(scope="module")
def robot():
    return load_robot(PAPER_ROBOT)


@pytest.fixture(scope="module")
def k_h(robot):
    return synthesise(robot).K_H
