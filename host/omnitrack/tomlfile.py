"""A TOML file read as hostile input: what cannot be read or parsed is one InputError naming the
file and the cause."""

import tomllib
from pathlib import Path

from omnitrack.errors import InputError


def load(path) -> dict:
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
