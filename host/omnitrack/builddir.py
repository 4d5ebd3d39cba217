"""Where the built artefacts are: the plant, the firmware, and the code generated from hil/msg.

The build directory is $OMNITRACK_BUILD_DIR, or `build` in the current directory (the project's
own, where make and the tests run). `omnitrack --build-dir DIR` sets the variable, so that the
processes a run starts see the same directory.
"""

import os
from pathlib import Path

from omnitrack.errors import InputError

ENV_VAR = "OMNITRACK_BUILD_DIR"
DEFAULT = "build"


def build_dir() -> Path:
    return Path(os.environ.get(ENV_VAR) or DEFAULT).absolute()


def path(*parts: str) -> Path:
    """A path inside the build directory."""
    return build_dir().joinpath(*parts)


MAKE_HINT = f"run `make` first, or set {ENV_VAR} to the build directory"


def require_executable(exe: Path, what: str, hint: str | None = MAKE_HINT) -> Path:
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        raise InputError(f"no {what} at {exe}" + (f"; {hint}" if hint else ""))
    return exe
