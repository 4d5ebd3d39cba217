"""Failures say their real cause: a bad plant parameter names the parameter, a firmware that
cannot start says why, and a log cut inside an event header is reported as cut (exit 3)."""

import shutil
import subprocess
import sys

import pytest

from hil_support import FIRMWARE, ROOT, SCENARIOS


def cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    "override, cause",
    [("mass_kg=-5", "mass_kg: must be > 0"), ("control_period_s=0", "control_period_s")],
)
def test_a_bad_plant_parameter_names_itself(tmp_path, override, cause):
    res = cli(
        "hil",
        "run",
        SCENARIOS / "circle.toml",
        "--set",
        override,
        "--duration",
        "1",
        "--out",
        tmp_path,
        "--quiet",
    )
    assert res.returncode != 0
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and cause in last, res.stderr
    assert "--lcm-url URL" not in last  # the cause, not the usage text


def test_a_firmware_that_cannot_start_says_why():
    res = subprocess.run(
        [str(FIRMWARE), "--lcm-url", "udpm://239.255.76.67:7667?ttl=0", "--prefix", "P" * 300],
        capture_output=True,
        text=True,
        timeout=10,
    )
    assert res.returncode == 1
    assert "error: --prefix is too long" in res.stderr
    assert "error: the firmware stopped: the link failed" in res.stderr


@pytest.mark.parametrize("cut", [1, 2, 3])
def test_a_log_cut_inside_an_event_header_is_reported(tmp_path, cut):
    # A whole bench log, then the first `cut` bytes of another event's header.
    res = cli(
        "hil",
        "run",
        SCENARIOS / "circle.toml",
        "--duration",
        "0.05",
        "--out",
        tmp_path / "run",
        "--quiet",
        "--bench",
    )
    assert res.returncode == 0, res.stderr
    log = tmp_path / "cut.lcmlog"
    shutil.copy(tmp_path / "run" / "run.lcmlog", log)
    whole = log.read_bytes()
    assert cli("log", "info", log).returncode == 0
    log.write_bytes(whole + whole[:cut])
    for command in ("info", "metrics"):
        res = cli("log", command, log)
        assert res.returncode == 3, (command, cut, res.stderr)
        assert f"truncated or corrupt event at byte {len(whole)}" in res.stderr
