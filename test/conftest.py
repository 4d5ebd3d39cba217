# Every test runs in the project directory, against its build: the tools take the relative
# paths of the command line and of the tests' own scenario files from the current directory,
# binaries from the build one.
import os
from pathlib import Path

import pytest

from omnitrack import builddir

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault(builddir.ENV_VAR, str(ROOT / "build"))


@pytest.fixture(autouse=True)
def in_project_directory(monkeypatch):
    monkeypatch.chdir(ROOT)
