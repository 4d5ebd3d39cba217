"""Fixtures of the closed-loop bench tests: built artifacts and the firmware under test."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from omnitrack.hil.bench import plant_executable
from omnitrack.hil.target import posix_firmware

ROOT = Path(__file__).resolve().parents[2]
PLANT = plant_executable()
FIRMWARE = posix_firmware()
STANDIN = Path(__file__).resolve().parent / "standin-fw"
SCENARIOS = ROOT / "hil" / "scenarios"


@pytest.fixture(scope="session")
def plant_bin():
    if not PLANT.exists():
        pytest.fail(f"{PLANT} is not built; run `make`")
    return PLANT


@pytest.fixture(scope="session")
def target():
    """The bench target under test: the posix firmware, as the bench runs it
    (OMNITRACK_TEST_FIRMWARE=standin swaps in the Python stand-in, for work on the bench alone)."""
    if os.environ.get("OMNITRACK_TEST_FIRMWARE") == "standin":
        return "standin"
    if not FIRMWARE.exists():
        pytest.fail(f"{FIRMWARE} is not built; run `make`")
    return "posix"


def run_plant(*args, check=True):
    """Runs the plant without LCM (--open-loop) and returns its JSON report."""
    proc = subprocess.run([str(PLANT), *map(str, args)], capture_output=True, text=True, timeout=60)
    if check:
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)
    return proc


def omnitrack_cli(*args, timeout=600):
    """`omnitrack ARGS...` in a process of its own, from the checkout, its output kept."""
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def hil_cli(*args, timeout=600):
    return omnitrack_cli("hil", *args, timeout=timeout)


def circle_plan(out):
    """A timing plan of the circle on its default plant's own parameters (a small grid), in
    `out`: the planned runs' tests' plan."""
    proc = omnitrack_cli(
        "path", "plan", SCENARIOS / "circle.toml", "--model-is-plant", "--grid", "3000",
        "--out", out,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return out


def children(pid):
    """(pid, argv) of each child process of `pid`."""
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
                cmdline = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                yield int(entry.name), [c.decode() for c in cmdline if c]


RUN_NAME = "omnitrack-run"  # a campaign run's process, forked by its worker's launcher


def stderr_of(pid: int) -> str:
    """Where process `pid` writes its stderr ("" if it is gone)."""
    try:
        return os.readlink(f"/proc/{pid}/fd/2")
    except OSError:
        return ""


def is_run_process(pid: int) -> bool:
    """Whether `pid` is a campaign run's process: named omnitrack-run by its launcher."""
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip() == RUN_NAME
    except OSError:
        return False
