import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAPER_ROBOT = ROOT / "gains" / "paper_robot.toml"
PAPER_HEADER = ROOT / "gains" / "paper_robot_gains.h"


@pytest.fixture
def paper_text():
    return PAPER_ROBOT.read_text()


@pytest.fixture
def omnitrack_cmd():
    return [sys.executable, "-m", "omnitrack"]


@pytest.fixture(autouse=True)
def fixed_hash_seed():
    os.environ.setdefault("PYTHONHASHSEED", "0")
