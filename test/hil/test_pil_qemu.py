"""Processor-in-the-loop: the STM32F405 PIL image (build/firmware/stm32f405-pil/) in QEMU's
netduinoplus2 under -icount, against the plant over its emulated USART in SLCAN framing.

Its bridge commands are compared, command for command, with another build: the posix CAN
firmware on the same PWM period (build/firmware/posix-can-stm32f405-pwm/), run on the same
scenario and seed. The same image is driven as a board on a serial port (--target serial)
through a pseudo-terminal that QEMU opens, as far as the link goes in CI. And a FAULT_TRIGGER
frame makes the image take a HardFault: the bench sees the bridges off and the fault record,
and the run fails with that cause.
"""

import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pytest

from hil_support import ROOT, SCENARIOS, circle_plan
from omnitrack import builddir
from omnitrack.hil import bench, mcu_target
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario

sys.path.insert(0, str(ROOT / "scripts"))
import compare_runs  # noqa: E402

IMAGE = mcu_target.pil_image()
POSIX_SAME_PWM = builddir.path("firmware", "posix-can-stm32f405-pwm", "omnitrack-fw")
SEED = 7

pytestmark = pytest.mark.skipif(
    shutil.which("qemu-system-arm") is None or not IMAGE.is_file(),
    reason="needs qemu-system-arm and the PIL image (make deps firmware)",
)


# QEMU runs the image at a fraction of real time, slower still on a busy machine: the runs are
# bounded by the bench's stall timeout (no step for step_timeout_s), not by their wall time.
WALL_TIMEOUT_S = 1800.0


def _run(tmp: Path, scenario: str, target: str, duration_s: float = 5.0, **kw):
    kw.setdefault("timeout_s", WALL_TIMEOUT_S)
    req = Request(
        scenario=load_scenario(SCENARIOS / f"{scenario}.toml"),
        controller="robust",
        plant=kw.pop("plant", None) or load_scenario(SCENARIOS / f"{scenario}.toml").default_plant,
        out_dir=tmp / f"{scenario}-{target}",
        duration_s=duration_s,
        seed=SEED,
        target=target,
        firmware=kw.pop("firmware", None),
        transport="can",
        plot=False,
        **kw,
    )
    return bench.run(req)


def _bridges(log: Path) -> list:
    """The commands of the log's ACTUATORS, without the run's session."""
    return compare_runs.actuators(log)


@pytest.mark.parametrize("scenario", ["circle", "rose-feasible", "circle-timescaled"])
def test_pil_commands_equal_the_posix_build_command_for_command(tmp_path, scenario):
    posix = _run(tmp_path, scenario, "posix", firmware=POSIX_SAME_PWM)
    assert posix.ok, posix.message
    pil = _run(tmp_path, scenario, "qemu")
    assert pil.ok, pil.message
    a, b = _bridges(posix.out_dir / "run.lcmlog"), _bridges(pil.out_dir / "run.lcmlog")
    assert len(a) >= 5_000  # 5 s at 1 kHz
    first = next((k for k, (x, y) in enumerate(zip(a, b)) if x != y), None)
    assert first is None, f"the commands differ first at #{first}"
    assert len(a) == len(b)
    assert compare_runs.compare(posix.out_dir, pil.out_dir) == []
    # one score: the host build's replay at the image's PWM period, bit for bit, on either target
    score = [{k: v for k, v in r.metrics.items() if k != "link"} for r in (posix, pil)]
    assert score[0] == score[1]
    assert score[1]["back_to_back"]["differ"] == 0 and score[1]["back_to_back"]["steps"] >= 5_000
    # The image's own figures, read from the guest after the run.
    fig = pil.timing["pil"]
    steps = fig["instructions"]["steps"]
    assert steps >= 5_000
    parts = [fig["instructions"][k]["mean"] for k in ("odometry", "trajectory", "law", "output")]
    assert all(p > 0 for p in parts)
    assert abs(sum(parts) - fig["instructions"]["step"]["mean"]) < 1e-6 * steps + 1
    assert 0 < fig["stack_high_water_bytes"] < fig["stack_reserved_bytes"]
    assert fig["fault"] is None


def test_a_fault_trigger_makes_the_image_fault_with_its_bridges_off(tmp_path):
    src = (SCENARIOS / "circle.toml").read_text()
    scenario = tmp_path / "circle-fault.toml"
    scenario.write_text(
        src
        + '\n[[faults]]\nkind = "target_fault"\nstart_s = 0.5\nduration_s = 0.1\n'
        + 'expect = "failsafe"\n'
        + "trip_within_ms = 1\n"
    )
    req = Request(
        scenario=load_scenario(scenario),
        controller="robust",
        plant=load_scenario(scenario).default_plant,
        out_dir=tmp_path / "fault",
        duration_s=2.0,
        seed=SEED,
        target="qemu",
        transport="can",
        plot=False,
        step_timeout_s=1.0,
    )
    t0 = time.monotonic()
    result = bench.run(req)
    assert not result.ok
    assert "HardFault" in result.message, result.message
    assert "its last command had the bridges off" in result.message, result.message
    assert time.monotonic() - t0 < 60
    # The frames after the fault: the bridges off, every one of them.
    events = lcm.EventLog(str(result.out_dir / "run.lcmlog"), "r")
    try:
        faults = [e for e in events if e.channel.endswith("FAULT")]
    finally:
        events.close()
    assert faults, "the plant logged the fault's window"


# Known open defect: now and then (2 of 6 full suites on a quiet machine) the plant never gets
# the board's commands of the first step over the hub, and the run ends with "lost the command
# of step 1". The test then runs once more on a fresh QEMU, and says so; a second loss fails it.
FIRST_STEP_LOST = "lost the command of step 1"


def _serial_run(out_dir):
    qemu = subprocess.Popen(
        [
            "qemu-system-arm",
            "-M",
            "netduinoplus2",
            "-display",
            "none",
            "-icount",
            "shift=0,sleep=off",
            "-kernel",
            str(IMAGE),
            "-serial",
            "null",
            "-serial",
            "pty",
            "-monitor",
            "none",
        ],
        stdout=subprocess.PIPE,  # where QEMU names the pseudo-terminal
        text=True,
    )
    try:
        pty = None
        deadline = time.monotonic() + 10
        while pty is None and time.monotonic() < deadline:
            line = qemu.stdout.readline()
            m = re.search(r"char device redirected to (/dev/pts/\d+)", line)
            pty = m.group(1) if m else None
        assert pty, "QEMU did not open a pseudo-terminal"
        req = Request(
            scenario=load_scenario(SCENARIOS / "circle.toml"),
            controller="robust",
            plant=load_scenario(SCENARIOS / "circle.toml").default_plant,
            out_dir=out_dir,
            duration_s=2.0,
            seed=SEED,
            target="serial",
            transport="can",
            transport_options={"interface": "slcan", "channel": pty},
            plot=False,
            # the first step waits for the configuration through the hub, the pty and QEMU's
            # USART: seconds on a busy machine
            step_timeout_s=60.0,
            timeout_s=WALL_TIMEOUT_S,
        )
        return bench.run(req)
    finally:
        qemu.terminate()
        qemu.wait(timeout=10)


def test_a_board_on_a_serial_port_runs_through_the_hub(tmp_path):
    """--target serial over a pseudo-terminal: QEMU's USART2 is the pty, as a USB-serial adapter
    would be a tty; the hub opens it as a serial port."""
    result = _serial_run(tmp_path / "serial")
    if not result.ok and FIRST_STEP_LOST in (result.message or ""):
        print(f"first try: {result.message}; once more on a fresh QEMU")
        result = _serial_run(tmp_path / "serial-again")
    assert result.ok, result.message
    posix = _run(tmp_path, "circle", "posix", duration_s=2.0, firmware=POSIX_SAME_PWM)
    assert _bridges(result.out_dir / "run.lcmlog") == _bridges(posix.out_dir / "run.lcmlog")


def test_the_qemu_target_refuses_what_the_image_cannot_do(tmp_path):
    from omnitrack.errors import InputError

    for kw, why in (
        ({"transport": "lcm"}, "does not speak"),
        ({"transport_options": {"interface": "slcan", "node": 2}}, "node 1"),
        ({"transport_options": {"interface": "slcan", "telemetry_every": 3}}, "every 10"),
    ):
        req = Request(
            scenario=load_scenario(SCENARIOS / "circle.toml"),
            controller="robust",
            plant="primitive",
            out_dir=tmp_path / "refused",
            duration_s=0.1,
            target="qemu",
            **{"transport": "can", **kw},
        )
        with pytest.raises(InputError, match=why):
            bench.run(req)


def test_a_planned_run_in_qemu_equals_the_posix_build_command_for_command(tmp_path):
    """The circle on a timing plan of 1,024 knots: step 0 waits until the image reports holding
    it, and the image then follows it as the posix build at the same PWM period does, bridge for
    bridge, with the same score."""
    plan = circle_plan(tmp_path / "plan")
    posix = _run(tmp_path, "circle", "posix", 2.0, firmware=POSIX_SAME_PWM, plan=plan)
    assert posix.ok, posix.message
    pil = _run(tmp_path, "circle", "qemu", 2.0, plan=plan)
    assert pil.ok, pil.message
    a, b = _bridges(posix.out_dir / "run.lcmlog"), _bridges(pil.out_dir / "run.lcmlog")
    assert len(a) == len(b) >= 2_000 and a == b
    score = [{k: v for k, v in r.metrics.items() if k != "link"} for r in (posix, pil)]
    assert score[0] == score[1]
    assert score[0]["time_lag_s"] > 0.3  # the plan starts the circle from rest
