"""The constants that firmware, plant and bench share (hil/msg/protocol.toml), read from the
module the build generates from it, <build>/gen/python/omnitrack_protocol.py.

Used as attributes, `protocol.CMD_RUN`; the module is loaded on the first use, so that the
tools which need no build (the gain design) run without one.
"""

import importlib.util
from pathlib import Path
from types import ModuleType

from omnitrack import builddir
from omnitrack.errors import InputError

MODULE = "omnitrack_protocol"
_loaded: dict[Path, ModuleType] = {}


def load() -> ModuleType:
    path = builddir.path("gen", "python", f"{MODULE}.py")
    module = _loaded.get(path)
    if module is None:
        spec = importlib.util.spec_from_file_location(MODULE, path)
        if spec is None or spec.loader is None or not path.is_file():
            raise InputError(
                f"generated protocol constants not found at {path}; {builddir.MAKE_HINT}"
            )
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        _loaded[path] = module
    return module


def __getattr__(name: str):
    """An integer constant, or, ENV_*, the name of an environment variable (a string)."""
    if not name.isupper():
        raise AttributeError(name)
    value = getattr(load(), name, None)
    kind = str if name.startswith("ENV_") else int
    if not isinstance(value, kind) or isinstance(value, bool):
        what = "environment variable's name" if kind is str else "integer constant"
        raise InputError(f"{load().__file__}: no {what} {name}; {builddir.MAKE_HINT}")
    return value
