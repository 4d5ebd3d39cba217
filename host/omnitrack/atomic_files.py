"""Atomic file output: write to a temporary file beside the target, then rename over it."""

import contextlib
import json
import os
import tempfile

from omnitrack import input_files
from omnitrack.errors import InputError


@contextlib.contextmanager
def atomic_outputs(paths):
    """Yields one temporary path per target; all are renamed into place only if the block
    succeeds."""
    temps = []
    try:
        for path in paths:
            directory = os.path.dirname(os.path.abspath(path))
            if not os.path.isdir(directory):
                raise InputError(f"{path}: directory {directory} does not exist")
            if os.path.isdir(path):
                raise InputError(f"{path}: is a directory, not a file to write")
            if os.path.exists(path) and not os.path.isfile(path):
                # the rename would put a regular file in place of a device or a FIFO
                raise InputError(
                    f"{path}: {input_files.kind(os.stat(path).st_mode)}, not a file to write"
                )
            try:
                fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", dir=directory)
            except OSError as exc:
                raise InputError(f"{path}: cannot write in {directory}: {exc.strerror}") from None
            # mkstemp makes the file 0600; an output takes the mode the umask gives
            os.fchmod(fd, 0o666 & ~_umask())
            os.close(fd)
            temps.append(tmp)
        yield temps
        # every target was checked above, so the renames do not stop half-way on a folder in the way
        for tmp, path in zip(temps, paths):
            os.replace(tmp, path)
        temps = []
    finally:
        for tmp in temps:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def make_dir(path) -> None:
    """Creates a directory and its parents; an output path that cannot be one is bad input."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{path}: cannot create the directory: {exc.strerror}") from None


def write_json_atomic(path, data):
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def write_text_atomic(path, text):
    with atomic_outputs([path]) as (tmp,):
        with open(tmp, "w") as f:
            f.write(text)
