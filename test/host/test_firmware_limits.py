"""The host applies exactly the firmware's own limits: what the firmware would refuse (or
truncate) is refused when the file is read, in one line naming the key, with exit 2; and any
robot file name gives a header that compiles."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "gains" / "paper_robot.toml"
CIRCLE = ROOT / "hil" / "scenarios" / "rose-feasible.toml"


def cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    "old, new, key",
    [
        (
            "control_period_s = 0.001",
            "control_period_s = 0.00001",
            "timing.control_period_s",
        ),  # 10 us
        ("control_period_s = 0.001", "control_period_s = 5000.0", "timing.control_period_s"),
        (
            "control_period_s = 0.001",
            "control_period_s = 0.0010005",
            "timing.control_period_s",
        ),  # 1000.5 us
        (
            "counts_per_rev = 8192",
            "counts_per_rev = 1099511627776",
            "encoder.counts_per_rev",
        ),  # 2^40
    ],
)
def test_robot_values_outside_the_firmware_range_are_refused(tmp_path, old, new, key):
    text = ROBOT.read_text()
    assert old in text
    robot = tmp_path / "robot.toml"
    robot.write_text(text.replace(old, new))
    res = cli("gains", "build", robot, "-o", tmp_path / "g.h", "--quiet")
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and key in res.stderr
    assert not (tmp_path / "g.h").exists()


def test_any_file_name_gives_a_header_that_compiles(tmp_path):
    robot = tmp_path / 'robot "quoted" \\ name?.toml'
    shutil.copy(ROBOT, robot)
    res = cli("gains", "build", robot, "-o", tmp_path / "g.h", "--quiet")
    assert res.returncode == 0, res.stderr
    unit = tmp_path / "unit.c"
    unit.write_text('#include "g.h"\nconst char *name = OT_GAINS_ROBOT_FILE;\n')
    cc = subprocess.run(
        [
            "gcc",
            "-std=c11",
            "-Wall",
            "-Werror",
            "-Wno-unused-const-variable",
            "-fsyntax-only",
            str(unit),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert cc.returncode == 0, cc.stderr


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("u_limit = 1.0", "u_limit = 1e9", "actuator.u_limit"),
        ("t0_s = 279.6", "t0_s = 0.5", "path.t0_s"),
    ],
)
def test_scenario_values_outside_the_firmware_range_are_refused(tmp_path, old, new, key):
    text = CIRCLE.read_text()
    assert old in text, old
    scenario = tmp_path / "s.toml"
    scenario.write_text(text.replace(old, new))
    res = cli("hil", "run", scenario, "--out", tmp_path / "out", "--quiet")
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and key in res.stderr
