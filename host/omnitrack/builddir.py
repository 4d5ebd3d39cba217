"""Where the built artefacts are: the plant, the firmware, and the code generated from hil/msg.

The build directory is $OMNITRACK_BUILD_DIR, else the project's own: <checkout>/build, where
make writes, or for an installed wheel the part of a build it carries (omnitrack/_data/build:
the generated code and the DBC, no executables). Never the current directory.
`omnitrack --build-dir DIR` sets the variable, so that the processes a run starts see the same
directory.
"""

import os
from pathlib import Path

from omnitrack import project
from omnitrack.errors import InputError

ENV_VAR = "OMNITRACK_BUILD_DIR"
DEFAULT = "build"


def default() -> Path:
    return project.root() / DEFAULT


def build_dir() -> Path:
    given = os.environ.get(ENV_VAR)
    return Path(given).absolute() if given else default()


def path(*parts: str) -> Path:
    """A path inside the build directory."""
    return build_dir().joinpath(*parts)


def _make_hint() -> str:
    top = project.checkout()
    if top is None:
        # a wheel has no compiled parts: they come from a checkout's build
        return (
            "this installed omnitrack has no compiled parts: run `make` in a checkout of the "
            f"project and pass --build-dir CHECKOUT/build (or set {ENV_VAR})"
        )
    return f"run `make` in {top} first, or set {ENV_VAR} to the build directory"


MAKE_HINT = _make_hint()


def require_executable(exe: Path, what: str, hint: str | None = MAKE_HINT) -> Path:
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        raise InputError(f"no {what} at {exe}" + (f"; {hint}" if hint else ""))
    return exe
