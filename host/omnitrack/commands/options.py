"""What the commands share of their command lines: the argparse types of a count, a number of
workers and a positive number, and the line that announces a design's build."""

import argparse
import math

# A count of runs or draws, and of processes at a time: far above any real one, far below what
# a value such as 2^63 would make a loop or the process table do.
COUNT_MAX = 1_000_000
WORKERS_MAX = 256


def positive(text):
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def finite(text):
    """A finite number (its range is the command's to check)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def _bounded(text, top):
    if not text.isdigit() or not 1 <= int(text) <= top:
        raise argparse.ArgumentTypeError(f"must be a positive integer, at most {top}, got {text!r}")
    return int(text)


def count(text):
    """A count of runs or draws: 1..COUNT_MAX."""
    return _bounded(text, COUNT_MAX)


def workers(text):
    """A number of worker processes: 1..WORKERS_MAX."""
    return _bounded(text, WORKERS_MAX)


def announce_build(variant) -> None:
    """The line printed before a design's firmware is built (hil/variants.py's Variant)."""
    print(f"building the firmware of {variant.robot_file} in {variant.directory} ...", flush=True)
