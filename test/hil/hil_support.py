"""Fixtures of the closed-loop bench tests: built artifacts and the firmware under test."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PLANT = ROOT / "build" / "hil" / "omnitrack-plant"
FIRMWARE = ROOT / "build" / "firmware" / "posix" / "omnitrack-fw"
STANDIN = Path(__file__).resolve().parent / "standin-fw"
SCENARIOS = ROOT / "hil" / "scenarios"


@pytest.fixture(scope="session")
def plant_bin():
    if not PLANT.exists():
        pytest.fail(f"{PLANT} is not built; run `make`")
    return PLANT


@pytest.fixture(scope="session")
def firmware():
    """The real firmware process, as the bench runs it (OMNITRACK_TEST_FIRMWARE=standin swaps
    in the Python stand-in, for work on the bench alone)."""
    if os.environ.get("OMNITRACK_TEST_FIRMWARE") == "standin":
        return STANDIN
    if not FIRMWARE.exists():
        pytest.fail(f"{FIRMWARE} is not built; run `make`")
    return FIRMWARE


@pytest.fixture(scope="session")
def standin():
    """A Python controller speaking the bench protocol, for tests of the plant and bench alone."""
    return STANDIN


def run_plant(*args, check=True):
    """Runs the plant without LCM (--open-loop) and returns its JSON report."""
    proc = subprocess.run([str(PLANT), *map(str, args)], capture_output=True, text=True, timeout=60)
    if check:
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)
    return proc


def hil_cli(*args, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", "hil", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )
