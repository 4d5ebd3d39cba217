# Fixtures and helpers live in host_support.py, importable by that unique name from every test
# module.
from host_support import *  # noqa: F401,F403
