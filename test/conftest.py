# Every test runs in the project directory, against its build: the tools take relative paths
# (scenario files, hil/plants.toml) from the current directory and binaries from the build one.
import os
from pathlib import Path

import pytest

from omnitrack import builddir

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault(builddir.ENV_VAR, str(ROOT / "build"))


@pytest.fixture(autouse=True)
def in_project_directory(monkeypatch):
    monkeypatch.chdir(ROOT)
