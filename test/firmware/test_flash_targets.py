"""`make flash`, `make flash-serial` and `make flash-dfu`: each invokes its tool with the
STM32F405 image and 0x08000000 (checked with stand-in tools on PATH that record their
arguments), and with no probe, port or device attached each fails within seconds with one
line naming what is missing (the real tools, on this machine's empty USB and serial ports)."""

import os
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
IMAGE = ROOT / "build" / "firmware" / "stm32f405" / "omnitrack-fw"


def make(*args, env=None, timeout=60):
    t0 = time.monotonic()
    proc = subprocess.run(
        ["make", "-s", "--no-print-directory", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
    return proc, time.monotonic() - t0


@pytest.fixture
def recording_tools(tmp_path):
    """openocd, stm32flash and dfu-util that record their arguments, one per line, and succeed."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in ("openocd", "stm32flash", "dfu-util"):
        script = bin_dir / tool
        script.write_text(f'#!/bin/sh\nprintf "%s\\n" "$@" > "{tmp_path}/{tool}.args"\n')
        script.chmod(0o755)
    env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}"}

    def args(tool):
        return (tmp_path / f"{tool}.args").read_text().splitlines()

    return env, args


@pytest.mark.parametrize(
    "probe, interface",
    [
        ("stlink", "interface/stlink.cfg"),
        ("cmsis-dap", "interface/cmsis-dap.cfg"),
        ("jlink", "interface/jlink.cfg"),
    ],
)
def test_flash_programs_the_elf_through_the_chosen_probe(recording_tools, probe, interface):
    env, args = recording_tools
    proc, _ = make("flash", f"PROBE={probe}", env=env)
    assert proc.returncode == 0, proc.stderr
    a = args("openocd")
    assert a[a.index("-f") + 1] == interface
    assert "target/stm32f4x.cfg" in a
    # the ELF puts its vector table at 0x08000000 itself; the image test checks that it does
    assert f"program {IMAGE}.elf verify reset exit" in a


def test_flash_serial_writes_the_bin_at_the_start_of_flash(recording_tools):
    env, args = recording_tools
    proc, _ = make("flash-serial", "PORT=/dev/null", env=env)  # a character device stands in
    assert proc.returncode == 0, proc.stderr
    a = args("stm32flash")
    assert a[a.index("-w") + 1] == f"{IMAGE}.bin"
    assert a[a.index("-S") + 1] == "0x08000000" and a[a.index("-g") + 1] == "0x08000000"
    assert a[-1] == "/dev/null"


def test_flash_dfu_downloads_the_bin_at_the_start_of_flash(recording_tools):
    env, args = recording_tools
    proc, _ = make("flash-dfu", env=env)
    assert proc.returncode == 0, proc.stderr
    a = args("dfu-util")
    assert a[a.index("-D") + 1] == f"{IMAGE}.bin"
    assert a[a.index("-s") + 1] == "0x08000000:leave"
    assert a[a.index("-d") + 1] == "0483:df11"


@pytest.mark.parametrize(
    "args, cause",
    [
        (["flash"], "no stlink probe"),
        (["flash", "PROBE=cmsis-dap"], "no cmsis-dap probe"),
        (["flash", "PROBE=jlink"], "no jlink probe"),
        (["flash", "PROBE=usb'; rm -rf x"], "PROBE must be stlink, cmsis-dap or jlink"),
        (["flash-serial"], "needs PORT="),
        (["flash-serial", "PORT=/dev/ttyNOSUCH0"], "no serial port at /dev/ttyNOSUCH0"),
        (["flash-dfu"], "no DFU device"),
    ],
)
def test_with_nothing_attached_each_fails_in_seconds_with_one_line(args, cause):
    proc, took = make(*args)
    assert proc.returncode != 0
    assert took < 20.0
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and cause in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr
