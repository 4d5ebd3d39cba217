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


_SCALARS = {"int8_t": "i1", "int16_t": "i2", "int32_t": "i4", "int64_t": "i8", "double": "f8"}


def record_dtype(cls):
    """The numpy dtype of a fixed-size type's encoding, fingerprint first (big-endian): a run of
    encoded messages is then one array, read without decoding each."""
    import numpy as np  # here: a log's head is read before numpy loads (logs/log_head.py)

    fields: list[tuple] = [("fingerprint", ">u8")]
    for name, kind, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
        if kind not in _SCALARS or not all(isinstance(d, int) for d in dims or ()):
            raise ValueError(f"{cls.__name__}.{name}: not of a fixed size")
        fields.append((name, ">" + _SCALARS[kind], tuple(dims or ())))
    return np.dtype(fields)
