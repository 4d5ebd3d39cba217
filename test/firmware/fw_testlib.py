"""Shared helpers for the firmware tests: paths of the built tools and CSV round trips."""

import io
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"
HOST_BIN = BUILD / "host" / "bin"
FW_BUILD = BUILD / "firmware"
PAPER_ROBOT = ROOT / "gains" / "paper_robot.toml"

Q20 = 2.0**-20  # one LSB of Q11.20
Q28 = 2.0**-28  # one LSB of Q3.28


def tool(name: str) -> Path:
    path = HOST_BIN / name
    assert path.exists(), f"{path} is not built (run `make firmware`)"
    return path


def run_csv(cmd, header, rows, check=True):
    """Feeds a header and rows of numbers as CSV to cmd; returns (returncode, array, stderr)."""
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    np.savetxt(buf, np.asarray(rows, dtype=float), delimiter=",", fmt="%.17g")
    res = subprocess.run(
        [str(c) for c in cmd], input=buf.getvalue(), capture_output=True, text=True
    )
    if check:
        assert res.returncode == 0, res.stderr
    return res


def parse_csv(text: str):
    lines = text.strip().splitlines()
    names = lines[0].split(",")
    data = (
        np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
        if len(lines) > 1
        else np.zeros((0, len(names)))
    )
    return names, data


def arm_undefined(lib: Path) -> set:
    """The symbols an ARM archive references but does not define (arm-none-eabi-nm -u)."""
    assert lib.exists(), f"{lib} is not built"
    out = subprocess.run(
        ["arm-none-eabi-nm", "-u", str(lib)], capture_output=True, text=True, check=True
    ).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip().startswith("U")}
