"""Files read as hostile input: a regular file below a stated size, or one InputError naming the
file and the cause. A FIFO, a device, a socket or a directory is refused at once, before a read
could block or run without end.
"""

import json
import os
import stat
from typing import NoReturn

from omnitrack.errors import InputError

# Text inputs (robot, scenario, campaign, plant-set and fault files, JSON records): far above
# any real one, far below what a read of /dev/zero-like input could exhaust.
TEXT_MAX_BYTES = 16 * 2**20


def kind(mode: int) -> str:
    """What a file that is not a regular one is, for an error line."""
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _refuse(path, cause: str) -> NoReturn:
    raise InputError(f"{path}: {cause}")


def check_regular(path, what: str, max_bytes: int | None) -> int:
    """The size of `path` if it is a regular file of at most max_bytes; InputError otherwise."""
    try:
        st = os.stat(path)
    except OSError as exc:
        _refuse(path, f"cannot read: {exc.strerror}")
    if not stat.S_ISREG(st.st_mode):
        _refuse(path, f"{kind(st.st_mode)}, not a {what}")
    if max_bytes is not None and st.st_size > max_bytes:
        _refuse(path, f"{st.st_size} bytes, more than a {what} may hold ({max_bytes})")
    return st.st_size


def open_regular(path, what: str) -> int:
    """A read-only descriptor of `path`, which must be a regular file. Opened without blocking
    and checked on the open file, so that a file swapped for a FIFO after a check cannot hang
    a read."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        _refuse(path, f"cannot read: {exc.strerror}")
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        _refuse(path, f"{kind(st.st_mode)}, not a {what}")
    return fd


def read_bytes(path, what: str, max_bytes: int = TEXT_MAX_BYTES) -> bytes:
    """The bytes of a regular file of at most max_bytes."""
    with os.fdopen(open_regular(path, what), "rb") as f:
        data = f.read(max_bytes + 1)  # a file that grows meanwhile is still bounded
    if len(data) > max_bytes:
        _refuse(path, f"more than a {what} may hold ({max_bytes} bytes)")
    return data


def read_text(path, what: str, max_bytes: int = TEXT_MAX_BYTES) -> str:
    """The UTF-8 text of a regular file of at most max_bytes."""
    data = read_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        _refuse(path, f"not UTF-8 text (byte {exc.start})")


def read_json(path, what: str, max_bytes: int = TEXT_MAX_BYTES):
    """The JSON value of a regular file of at most max_bytes. Nesting past the parser's depth
    and integers past Python's digit limit are bad input, as are NaN and infinities."""
    text = read_text(path, what, max_bytes)

    def _no_constant(name):
        raise ValueError(f"{name} is not a JSON number")

    try:
        return json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        _refuse(path, f"not a {what}: JSON nested too deep")
    except ValueError as exc:  # json.JSONDecodeError, or an integer past the digit limit
        _refuse(path, f"not a {what}: not valid JSON: {exc}")


def tail_lines(path, max_bytes: int = 64 * 1024) -> list[str]:
    """The non-blank lines of the last max_bytes of a process's output file (none if it cannot
    be read): enough for its last words, however much it wrote before them."""
    try:
        with open(path, "rb") as f:
            f.seek(max(0, os.fstat(f.fileno()).st_size - max_bytes))
            data = f.read(max_bytes)
    except OSError:
        return []
    return [ln for ln in data.decode("utf-8", errors="replace").splitlines() if ln.strip()]
