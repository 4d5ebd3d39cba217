"""The board a firmware build runs on, from the board.json that the build writes beside each
firmware executable (from firmware/boards/<board>/board.toml): what the plant must match."""

import dataclasses
from pathlib import Path

from omnitrack import input_files
from omnitrack.errors import InputError

FILE_NAME = "board.json"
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
