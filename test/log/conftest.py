# Fixtures and helpers live in log_support.py, importable by that unique name from every test
# module.
from log_support import *  # noqa: F401,F403
