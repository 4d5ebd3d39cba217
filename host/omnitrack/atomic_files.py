"""Atomic file output: write to a temporary file beside the target, then rename over it."""

import contextlib
import json
import os
import tempfile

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
            fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", dir=directory)
            os.close(fd)
            temps.append(tmp)
        yield temps
        for tmp, path in zip(temps, paths):
            os.replace(tmp, path)
        temps = []
    finally:
        for tmp in temps:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)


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
