"""The compiled parts of the log tools (host/native/), where the build made them:
build/host/libomnitrack_logs.so, loaded with ctypes. The walk of an LCM log's events
(lcmlog_walk.c) gives the same walk as headers' numpy one, in one pass and about ten times
sooner; the path search (path_search.c) the same distances as path_error.LocalSearch's numpy
one; the exact sum (exact_sum.c) the bits of math.fsum, without a Python float per term.
Without the library (a wheel installed without a build) numpy's and math.fsum serve.
OMNITRACK_NUMPY_WALK=1 asks for numpy's (the tests compare the two), OMNITRACK_LOGS_LIBRARY=PATH
for another build of the library (`make test-native-san` gives the sanitisers' one)."""

import ctypes
import functools
import os
from pathlib import Path

import numpy as np

from omnitrack import builddir

LIBRARY = ("host", "libomnitrack_logs.so")
STOP_END, STOP_NO_HEADER, STOP_BAD_LENGTHS = 0, 1, 2
MAX_NAMES = 256  # distinct channels told apart here; a log with more goes to numpy's way


class _Walk(ctypes.Structure):
    _fields_ = [
        ("events", ctypes.c_int64),
        ("names", ctypes.c_int64),
        ("end", ctypes.c_int64),
        ("last", ctypes.c_int64),
        ("stop", ctypes.c_int32),
        ("bad_channel", ctypes.c_uint32),
        ("bad_data", ctypes.c_uint32),
    ]


_I64 = ctypes.POINTER(ctypes.c_int64)
_F64 = ctypes.POINTER(ctypes.c_double)


class Curve(ctypes.Structure):
    """path_search.c's struct ot_curve: segment k from (ax, ay)[k] along (dx, dy)[k]."""

    _fields_ = [
        *((name, _F64) for name in ("ax", "ay", "dx", "dy", "inv")),
        ("n", ctypes.c_int64),
        ("periodic", ctypes.c_int32),
    ]


class Search(ctypes.Structure):
    """path_search.c's struct ot_search: the search's settings and the state it carries."""

    _fields_ = [
        ("window", ctypes.c_int64),
        ("reach", ctypes.c_int64),
        ("on_curve_m", ctypes.c_double),
        ("restart_m", ctypes.c_double),
        ("k", ctypes.c_int64),
        ("k_max", ctypes.c_int64),
        ("k_set", ctypes.c_int64),
        ("has_k_set", ctypes.c_int32),
        ("set_on_curve", ctypes.c_int32),
        ("restarts", ctypes.c_int64),
        ("excess", ctypes.c_double),
    ]


def path_search(curve, search, rows: np.ndarray):
    """The distances of path_search.c for the rows (m, 4) of x, y, xd, yd, the state going on in
    `search` (a Search); curve: (Curve, the arrays it points into); None without the library."""
    lib = library()
    if lib is None:
        return None
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    dist = np.empty(len(rows), dtype=np.float64)
    lib.ot_path_search(ctypes.byref(curve[0]), ctypes.byref(search), rows.ctypes.data, len(rows),
                       dist.ctypes.data)  # fmt: skip
    return dist


def curve_of(a: np.ndarray, d: np.ndarray, inv: np.ndarray, periodic: bool):
    """(Curve, its arrays) for segments from a (n, 2) along d (n, 2), 1/|d|^2 inv."""
    arrays = [
        np.ascontiguousarray(v, dtype=np.float64) for v in (a[:, 0], a[:, 1], d[:, 0], d[:, 1], inv)
    ]
    c = Curve(*(v.ctypes.data_as(_F64) for v in arrays), len(arrays[0]), int(periodic))
    return c, arrays  # the arrays live as long as the Curve is used


@functools.cache
def library():
    """The loaded library, or None where it is not built (or the numpy walk is asked for)."""
    if os.environ.get("OMNITRACK_NUMPY_WALK") == "1":
        return None
    # another build of it (make test-native-san: the sanitisers' build)
    given = os.environ.get("OMNITRACK_LOGS_LIBRARY")
    path = Path(given) if given else builddir.path(*LIBRARY)
    if not path.is_file():
        return None
    try:
        lib = ctypes.CDLL(str(path))
    except OSError:
        return None
    lib.ot_lcmlog_walk.restype = ctypes.c_int64
    lib.ot_lcmlog_walk.argtypes = [
        ctypes.c_void_p, ctypes.c_int64, ctypes.c_uint32, ctypes.c_uint32, ctypes.c_int64,
        _I64, _I64, _I64, _I64, _I64, ctypes.c_void_p, ctypes.c_int32, _I64, ctypes.c_int64, _I64,
        _I64, ctypes.POINTER(_Walk),
    ]  # fmt: skip
    lib.ot_lcmlog_gather_be.restype = ctypes.c_int
    lib.ot_lcmlog_gather_be.argtypes = [
        ctypes.c_void_p, ctypes.c_int64, _I64, ctypes.c_int64, ctypes.c_int32, ctypes.c_void_p,
    ]  # fmt: skip
    lib.ot_path_search.restype = None
    lib.ot_path_search.argtypes = [
        ctypes.POINTER(Curve), ctypes.POINTER(Search), ctypes.c_void_p, ctypes.c_int64,
        ctypes.c_void_p,
    ]  # fmt: skip
    lib.ot_exact_sum.restype = ctypes.c_int
    lib.ot_exact_sum.argtypes = [ctypes.c_void_p, ctypes.c_int64, _F64]
    lib.ot_lcmlog_gather_rows.restype = ctypes.c_int
    lib.ot_lcmlog_gather_rows.argtypes = [
        ctypes.c_void_p, ctypes.c_int64, _I64, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p,
    ]  # fmt: skip
    return lib


def exact_sum(a: np.ndarray) -> float | None:
    """The correctly rounded sum of the doubles `a` (exact_sum.c), the bits math.fsum gives;
    None without the library, or where math.fsum's own rules are needed (a term that is not
    finite, an overflow)."""
    lib = library()
    if lib is None:
        return None
    a = np.ascontiguousarray(a, dtype=np.float64)
    out = ctypes.c_double()
    if lib.ot_exact_sum(a.ctypes.data, len(a), ctypes.byref(out)):
        return None
    return out.value


def gather_rows(u8: np.ndarray, dtype: np.dtype, at: np.ndarray):
    """The records of `dtype` whose bytes start at the offsets `at`, copied whole; None without
    the library."""
    lib = library()
    if lib is None:
        return None
    at = np.ascontiguousarray(at, dtype=np.int64)
    out = np.empty(len(at), dtype=dtype)
    if lib.ot_lcmlog_gather_rows(
        u8.ctypes.data, len(u8), _p(at), len(at), dtype.itemsize, out.ctypes.data
    ):
        raise IndexError("a record outside the log")  # the callers' offsets are inside it
    return out


def gather(u8: np.ndarray, dtype: str, at: np.ndarray):
    """The big-endian numbers of `dtype` (">i4", ">u8", ...) at the byte offsets `at`, as native
    numbers; None without the library, or for a dtype it does not read."""
    lib = library()
    dt = np.dtype(dtype)
    if lib is None or dt.byteorder != ">" or dt.itemsize not in (4, 8) or dt.kind not in "iu":
        return None
    at = np.ascontiguousarray(at, dtype=np.int64)
    out = np.empty(len(at), dtype=dt.newbyteorder("="))
    if lib.ot_lcmlog_gather_be(
        u8.ctypes.data, len(u8), _p(at), len(at), dt.itemsize, out.ctypes.data
    ):
        raise IndexError("a gather outside the log")  # the callers' offsets are inside it
    return out


def _p(a: np.ndarray):
    return a.ctypes.data_as(_I64)


HEAD_BYTES = 32  # of each event's data kept by the walk: a message's fingerprint, utime and seq


def walk(u8: np.ndarray, max_channel: int, max_data: int):
    """(stop, events, end, last, bad lengths, [starts, channel lens, data lens, event numbers,
    timestamps], heads, names) of the log whose bytes `u8` holds: heads[i] the first HEAD_BYTES
    of event i's data (zeros past its end); names (ids, firsts) each event's channel numbered in
    order of first appearance and the event where each first appears, or None for more than
    MAX_NAMES of them. None without the library."""
    lib = library()
    if lib is None:
        return None
    size = len(u8)
    # room for events of 64 bytes on average (a bench log's are over 150): pages that no
    # event fills are never touched; a log of smaller ones is walked again, as long as it needs
    capacity = size // 64 + 1
    while True:
        out = _Walk()
        arrays = [np.empty(capacity, dtype=np.int64) for _ in range(6)]
        heads = np.empty((capacity, HEAD_BYTES), dtype=np.uint8)
        firsts, scratch = np.empty(MAX_NAMES, dtype=np.int64), np.empty(MAX_NAMES, dtype=np.int64)
        n = lib.ot_lcmlog_walk(
            u8.ctypes.data, size, max_channel, max_data, capacity, *map(_p, arrays[:5]),
            heads.ctypes.data, HEAD_BYTES, _p(arrays[5]), MAX_NAMES, _p(firsts), _p(scratch), out,
        )  # fmt: skip
        if n <= capacity:
            break
        capacity = n
    cut = [a[:n] for a in arrays]
    names = None if out.names < 0 else (cut[5], firsts[: out.names].copy())
    stop = (out.stop, out.events, out.end, out.last, (out.bad_channel, out.bad_data))
    return *stop, cut[:5], heads[:n], names
