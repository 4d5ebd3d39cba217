"""A TOML file read as hostile input: what cannot be read or parsed is one InputError naming the
file and the cause."""

import tomllib
from pathlib import Path

from omnitrack import input_files
from omnitrack.errors import InputError


def load(path, what: str = "TOML file") -> dict:
    path = Path(path)
    text = input_files.read_text(path, what)
    try:
        return tomllib.loads(text)
    except ValueError as exc:
        # TOMLDecodeError, or an integer past Python's digit limit (int() of 5000 digits)
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        # tomllib parses nested arrays and tables by recursion
        raise InputError(f"{path}: not valid TOML: nested too deep") from None
