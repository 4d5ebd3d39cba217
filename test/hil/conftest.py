# Fixtures and helpers live in hil_support.py, importable by that unique name from every test
# module.
from hil_support import *  # noqa: F401,F403
