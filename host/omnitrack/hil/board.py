"""The board a firmware build runs on, from the board.json that the build writes beside each
firmware executable (from firmware/boards/<board>/board.toml): what the plant must match."""

import dataclasses
import json
from pathlib import Path

from omnitrack.errors import InputError

FILE_NAME = "board.json"


@dataclasses.dataclass(frozen=True)
class Board:
    name: str
    pwm_period_counts: int  # the compare value at 100 % duty


def read_board(path: Path) -> Board:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(
            f"no board description at {path} (the firmware's build writes it beside the executable)"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: must be a JSON object")
    name, period = data.get("board"), data.get("pwm_period_counts")
    if not isinstance(name, str) or not name:
        raise InputError(f"{path}: board: must be a non-empty string")
    if isinstance(period, bool) or not isinstance(period, int) or period <= 0:
        raise InputError(f"{path}: pwm_period_counts: must be a positive integer, got {period!r}")
    return Board(name, period)


def beside(executable: Path) -> Board:
    """The board description of a firmware executable: board.json in its folder."""
    return read_board(Path(executable).parent / FILE_NAME)
