"""Where the bench finds the built artifacts in the repository's build/ tree."""

import os
from pathlib import Path

from omnitrack.errors import UserError

REPO = Path(__file__).resolve().parents[3]
BUILD = REPO / "build"
PLANT_BIN = BUILD / "hil" / "omnitrack-plant"
FIRMWARE_BIN = BUILD / "firmware" / "posix" / "omnitrack-fw"
LCM_PYTHON = BUILD / "lcm" / "python"
SCENARIOS = REPO / "hil" / "scenarios"


def require_executable(path: Path, what: str) -> Path:
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise UserError(f"no {what} at {path}; run `make` first")
    return path
