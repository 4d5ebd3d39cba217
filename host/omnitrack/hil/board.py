"""The board a firmware build runs on, from the board.json that the build writes beside each
firmware executable (from firmware/boards/<board>/board.toml): what the plant must match."""

import dataclasses
from pathlib import Path

from omnitrack import builddir, input_files
from omnitrack.errors import InputError

FILE_NAME = "board.json"
# The ports the build declares (scripts/gen_ports.py, from firmware/boards/*/board.toml).
PORTS = ("mk", "ports.json")
MAX_BYTES = 64 * 1024
# The range scripts/gen_board.py writes; the plant takes any positive int, and the
# firmware's compare registers are 32-bit.
PWM_PERIOD_MAX = 1 << 20


@dataclasses.dataclass(frozen=True)
class Board:
    name: str
    pwm_period_counts: int  # the compare value at 100 % duty


def read_board(path: Path) -> Board:
    if not path.exists():
        raise InputError(
            f"no board description at {path} (the firmware's build writes it beside the executable)"
        )
    data = input_files.read_json(path, "board description", MAX_BYTES)
    if not isinstance(data, dict):
        raise InputError(f"{path}: must be a JSON object")
    name, period = data.get("board"), data.get("pwm_period_counts")
    if not isinstance(name, str) or not name:
        raise InputError(f"{path}: board: must be a non-empty string")
    if isinstance(period, bool) or not isinstance(period, int) or period <= 0:
        raise InputError(f"{path}: pwm_period_counts: must be a positive integer, got {period!r}")
    if period > PWM_PERIOD_MAX:
        raise InputError(f"{path}: pwm_period_counts: at most {PWM_PERIOD_MAX}, got {period}")
    return Board(name, period)


def beside(executable: Path) -> Board:
    """The board description of a firmware executable: board.json in its folder."""
    return read_board(Path(executable).parent / FILE_NAME)


@dataclasses.dataclass(frozen=True)
class QemuBoard:
    name: str
    machine: str  # qemu-system-arm -M
    image: Path  # the image QEMU boots, relative to the build directory's firmware/


def qemu_board() -> QemuBoard:
    """The board that QEMU models, from its board.toml's [qemu] table as the build declares it."""
    path = builddir.path(*PORTS)
    if not path.exists():
        raise InputError(f"no declaration of the firmware's ports at {path}; {builddir.MAKE_HINT}")
    data = input_files.read_json(path, "declaration of the ports", MAX_BYTES)
    boards = data.get("boards") if isinstance(data, dict) else None
    if not isinstance(boards, dict):
        raise InputError(f"{path}: boards: must be a JSON object")
    found = [
        (name, b["qemu"])
        for name, b in sorted(boards.items())
        if isinstance(b, dict) and b.get("qemu")
    ]
    if len(found) != 1:
        raise InputError(f"{path}: one board with a [qemu] table, found {len(found)}")
    name, qemu = found[0]
    machine, image = qemu.get("machine"), qemu.get("image")
    if not (isinstance(machine, str) and machine and isinstance(image, str) and image):
        raise InputError(f"{path}: boards.{name}.qemu: a machine and an image")
    return QemuBoard(name, machine, Path(image))
