# Every test runs in the project directory, against its build: the tools take the relative
# paths of the command line and of the tests' own scenario files from the current directory,
# binaries from the build one.
import os
import signal
from pathlib import Path

import pytest

from omnitrack import builddir

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault(builddir.ENV_VAR, str(ROOT / "build"))


@pytest.fixture(autouse=True)
def in_project_directory(monkeypatch):
    monkeypatch.chdir(ROOT)


def pytest_configure(config):
    # A shell starts a background job with SIGINT ignored, and a process that the tests start
    # would inherit that: Python then never turns SIGINT into KeyboardInterrupt, and the tests
    # of what Ctrl-C does would see nothing. The tests' processes start as from a terminal.
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
