"""The LCM types that lcm-gen writes into <build>/lcm/python (package omnitrack_lcm.omnitrack)."""

import importlib
import sys
from types import ModuleType

from omnitrack import builddir
from omnitrack.errors import InputError


def load() -> ModuleType:
    """Returns the generated package; its classes are sensors_t, actuators_t, ..."""
    root = builddir.path("lcm", "python")
    if not (root / "omnitrack_lcm").is_dir():
        raise InputError(f"generated LCM types not found in {root}; {builddir.MAKE_HINT}")
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    return importlib.import_module("omnitrack_lcm.omnitrack")
