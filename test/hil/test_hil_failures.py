"""Failure paths: each ends the run non-zero with a one-line cause, the log left readable."""

import json
import os
import signal
import subprocess
import sys
import time

import lcm
import pytest

from hil_support import FIRMWARE, ROOT, SCENARIOS, children, hil_cli
from omnitrack.logs import metrics as run_metrics
from omnitrack.messages import protocol


def _one_error_line(stderr):
    lines = [ln for ln in stderr.splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1, stderr
    return lines[0]


def test_killing_the_firmware_mid_run_fails_with_a_readable_log(tmp_path, target):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "omnitrack",
            "hil",
            "run",
            SCENARIOS / "rose-feasible.toml",
            "--out",
            out,
            "--duration",
            "120",
            "--target",
            target,
            "--quiet",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        part = out / "run.lcmlog.part"
        deadline = time.monotonic() + 60
        while not (part.exists() and part.stat().st_size > 300_000):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.01)
        fw = [
            pid
            for pid, argv in children(proc.pid)
            if "--prefix" in argv and not argv[0].endswith("omnitrack-plant")
        ]
        assert len(fw) == 1
        os.kill(fw[0], signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    line = _one_error_line(stderr)
    assert "firmware was killed by SIGKILL at step" in line
    assert not (out / "metrics.json").exists()
    # The log up to the kill is complete event by event, and scores as an incomplete run.
    events = sum(1 for _ in lcm.EventLog(str(out / "run.lcmlog"), "r"))
    assert events > 1000
    m = run_metrics.compute_metrics(out / "run.lcmlog")
    assert 0 < m["steps"] < m["expected_steps"] and m["missing_steps"] > 0 and not m["ok"]


@pytest.mark.parametrize(
    "fault, cause",
    [
        ("--drop-step 500", "lost the command of step 500: no actuators within"),
        ("--skip-ahead 700", "out-of-order command: got seq 701 while waiting for 700"),
    ],
)
def test_lost_and_out_of_order_commands_end_the_run(tmp_path, fault, cause):
    env = dict(os.environ, STANDIN_ARGS=fault)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "omnitrack",
            "hil",
            "run",
            SCENARIOS / "circle.toml",
            "--out",
            tmp_path,
            "--duration",
            "2",
            "--target",
            "standin",
            "--quiet",
            "--step-timeout",
            "0.5",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode != 0
    assert cause in _one_error_line(proc.stderr)
    assert sum(1 for _ in lcm.EventLog(str(tmp_path / "run.lcmlog"), "r")) > 0


@pytest.mark.parametrize(
    "edit, args, cause",
    [
        (None, ["--plant", "heavy"], "unknown plant 'heavy'"),
        (('kind = "rose"', 'kind = "spiral"'), [], "path.kind: must be one of"),
        (("u_limit = 1.0", "u_limit = -1.0"), [], "actuator.u_limit: must be > 0"),
        (
            ("[paper]", "[plants.extra]\nmass_g = 3\n[paper]"),
            [],
            "plants.extra.mass_g: unknown plant parameter",
        ),
        (("t0_s = 279.6", "t0_s = [1"), [], "not valid TOML"),
        (
            ("t0_s = 279.6", "t0_s = 279.6\ntime_scaling = 1"),
            [],
            "path.time_scaling: must be true or false, got 1",
        ),
        (
            ("t0_s = 279.6", 't0_s = 279.6\ntime_scaling = "yes"'),
            [],
            "path.time_scaling: must be true or false, got 'yes'",
        ),
    ],
)
def test_bad_scenarios_are_refused_in_one_line(tmp_path, edit, args, cause):
    text = (SCENARIOS / "rose-feasible.toml").read_text()
    if edit:
        assert edit[0] in text
        text = text.replace(edit[0], edit[1])
    path = tmp_path / "bad.toml"
    path.write_text(text)
    proc = hil_cli("run", path, "--out", tmp_path / "out", *args)
    assert proc.returncode == 2
    assert cause in _one_error_line(proc.stderr)
    assert proc.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_missing_scenario_file(tmp_path):
    proc = hil_cli("run", tmp_path / "nope.toml", "--out", tmp_path / "out")
    assert proc.returncode == 2
    assert "nope.toml: cannot read" in _one_error_line(proc.stderr)


def test_missing_firmware_executable(tmp_path):
    proc = hil_cli(
        "run",
        SCENARIOS / "circle.toml",
        "--out",
        tmp_path / "out",
        "--firmware",
        tmp_path / "no-such-fw",
    )
    assert proc.returncode == 2
    assert "no firmware executable at" in _one_error_line(proc.stderr)
    assert not (tmp_path / "out").exists()


def _firmware(tmp_path, script, board=None):
    """An executable with the posix board's description beside it, or `board` as its text."""
    fw = tmp_path / "fw" / "broken-fw"
    fw.parent.mkdir()
    fw.write_text(script)
    fw.chmod(0o755)
    if board is not False:
        posix = (FIRMWARE.parent / "board.json").read_text()
        (fw.parent / "board.json").write_text(posix if board is None else board)
    return fw


def test_a_firmware_that_dies_at_start_is_named(tmp_path):
    fw = _firmware(tmp_path, "#!/bin/sh\necho 'error: cannot open the bridges' >&2\nexit 3\n")
    proc = hil_cli(
        "run", SCENARIOS / "circle.toml", "--out", tmp_path / "out", "--firmware", fw, "--quiet"
    )
    assert proc.returncode == 1
    line = _one_error_line(proc.stderr)
    assert "firmware exited with status 3" in line and "cannot open the bridges" in line


def test_a_firmware_that_cannot_be_executed_is_named(tmp_path):
    fw = _firmware(tmp_path, "not a program\n")
    proc = hil_cli(
        "run", SCENARIOS / "circle.toml", "--out", tmp_path / "out", "--firmware", fw, "--quiet"
    )
    assert proc.returncode == 1
    assert "the firmware could not be started: Exec format error" in _one_error_line(proc.stderr)
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "board, cause",
    [
        (False, "no board description at"),
        ("{not json", "board.json: not a board description: not valid JSON"),
        ('{"board": "posix", "pwm_period_counts": 0}', "pwm_period_counts: must be a positive"),
        ('["posix", 4096]', "board.json: must be a JSON object"),
        # the plant would take it, and drive with a period that no board generated
        ('{"board": "posix", "pwm_period_counts": 1099511627776}', "pwm_period_counts: at most"),
        ('{"board": "posix", "pwm_period_counts": ' + "9" * 5000 + "}", "not valid JSON"),
        ('{"board": "posix", "pwm_period_counts": NaN}', "NaN is not a JSON number"),
        ("[" * 20_000, "nested too deep"),
        (" " * 100_000, "more than a board description may hold"),
        ("fifo", "board.json: a FIFO, not a board description"),
    ],
)
def test_a_firmware_without_a_good_board_description_is_refused(tmp_path, board, cause):
    fw = _firmware(tmp_path, "#!/bin/sh\nexit 0\n", False if board == "fifo" else board)
    if board == "fifo":  # no writer: a blocking read would wait for ever
        os.mkfifo(fw.parent / "board.json")
    proc = hil_cli("run", SCENARIOS / "circle.toml", "--out", tmp_path / "out", "--firmware", fw)
    assert proc.returncode == 2
    assert cause in _one_error_line(proc.stderr)
    assert proc.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args, cause",
    [
        (["--set", "mass_g=3"], "plant override: mass_g: unknown plant parameter"),
        (["--set", "coulomb_friction_n=0.1,0.2"], "coulomb_friction_n: must be a list of 3"),
        (["--set", "pwm_period_counts=100"], "pwm_period_counts: unknown plant parameter"),
        (["--set", "mass_kg"], "must be KEY=VALUE"),
        (["--set", "mass_kg=heavy"], "not a number"),
        (["--seed", "-1"], "--seed"),
        (["--target", "jtag"], "--target: invalid choice"),
        (["--target", "qemu", "--link", "lcm"], "target qemu does not speak over this transport"),
        (["--target", "serial", "--can-channel", "/dev/nonexistent"], "no serial port at"),
        (["--target", "serial"], "--can-channel names the board's serial port"),
        (["--transport", "fake"], "--transport: invalid choice"),
    ],
)
def test_bad_run_options_are_refused_in_one_line(tmp_path, args, cause):
    proc = hil_cli("run", SCENARIOS / "circle.toml", "--out", tmp_path / "out", *args)
    assert proc.returncode == 2
    assert cause in proc.stderr.strip().splitlines()[-1]
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_disarmed_firmware_fails_the_run(tmp_path, target):
    """Encoder readings that jump farther than a wheel can turn are a fault: the failsafe trips
    and holds the bridges in the safe state from then on (docs/interfaces.md), which the metrics
    see in the status bits, and the run fails naming the cause. (A u_limit beyond the
    firmware's range no longer gets this far: the scenario is refused on reading.)"""
    if target != "posix":
        pytest.skip("the stand-in has no encoder plausibility check")
    proc = hil_cli(
        "run",
        SCENARIOS / "circle.toml",
        "--set",
        "encoder_noise_counts=100000",
        "--out",
        tmp_path / "out",
        "--duration",
        "0.5",
        "--target",
        target,
        "--quiet",
    )
    assert proc.returncode == 1
    line = _one_error_line(proc.stderr)
    assert "the failsafe tripped at step" in line and "an encoder step no wheel can make" in line
    m = run_metrics.compute_metrics(tmp_path / "out" / "run.lcmlog")
    assert not m["ok"] and m["status_errors"] & protocol.STATUS_ERR_ENCODER
    assert m["disarmed_steps"] >= m["steps"] - 2


def test_a_path_beyond_the_actuators_is_reported_as_diverged(tmp_path, target):
    """The rose in 30 s at |u| <= 0.3: the robot falls metres behind X_d."""
    text = (SCENARIOS / "rose-paper.toml").read_text()
    for old, new in [
        ("t0_s = 150.0", "t0_s = 30.0"),
        ("duration_s = 150.0", "duration_s = 30.0"),
        ("u_limit = 100.0", "u_limit = 0.3"),
    ]:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "too-fast.toml"
    path.write_text(text)
    proc = hil_cli("run", path, "--out", tmp_path / "out", "--target", target, "--quiet")
    assert proc.returncode == 1
    assert "the run diverged: max position error" in _one_error_line(proc.stderr)
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["diverged"] and not m["ok"] and m["saturated_fraction"] > 0.5


def test_an_output_directory_that_cannot_be_made_is_refused(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory\n")
    proc = hil_cli("run", SCENARIOS / "circle.toml", "--out", blocker / "run")
    assert proc.returncode == 2
    assert "cannot create the directory" in _one_error_line(proc.stderr)
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("link", ["lcm", "sil"])
def test_a_log_that_cannot_be_written_fails_the_run_with_its_cause(tmp_path, target, link):
    if target != "posix":
        pytest.skip("the plant's log, not the target's")
    if not os.path.exists("/dev/full"):
        pytest.skip("needs /dev/full")
    out = tmp_path / "full"
    out.mkdir()
    # the plant writes run.lcmlog.part: every write to it fails as on a full disk
    (out / "run.lcmlog.part").symlink_to("/dev/full")
    proc = hil_cli(
        "run", SCENARIOS / "circle.toml", "--link", link, "--out", out, "--duration", "3"
    )
    assert proc.returncode == 1
    assert "writing the log failed at step" in _one_error_line(proc.stderr)
    assert not (out / "metrics.json").exists()
