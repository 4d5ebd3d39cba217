"""Where the bench finds the built artifacts: the repository's build/ tree and the lcm wheel."""

import os
from pathlib import Path

import lcm

from omnitrack.errors import UserError

REPO = Path(__file__).resolve().parents[3]
BUILD = REPO / "build"
PLANT_BIN = BUILD / "hil" / "omnitrack-plant"
FIRMWARE_BIN = BUILD / "firmware" / "posix" / "omnitrack-fw"
LCM_PYTHON = BUILD / "lcm" / "python"
SCENARIOS = REPO / "hil" / "scenarios"
LCM_LOGGER = Path(lcm.LCM_BIN_DIR).resolve() / "lcm-logger"


def require_executable(path: Path, what: str) -> Path:
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise UserError(f"{what} not found at {path}; run `make` first")
    return path


def logger_bin() -> Path:
    return require_executable(LCM_LOGGER, "lcm-logger (from the lcm wheel)")
