"""Streams the events of an LCM log, and says where and why it stopped: omnitrack's own reader
(omnitrack.logs.lcmlog), which checks every event header against the file before it reads a
message. lcm's reader is the tests' reference (test/log/lcm_reference.py)."""

import os
import sys
import time

from omnitrack import input_files
from omnitrack.errors import InputError
from omnitrack.logs import headers
from omnitrack.logs.lcmlog import LcmLog, Stops

LCM_SYNC = headers.SYNC.to_bytes(4, "big")  # the word that opens every event of an LCM log


class LogEvents(Stops):
    """Iterate once over the events of a log. After the loop, truncated_at is the byte offset
    where reading stopped short of the end of the file, or None when the log ended cleanly."""

    def __init__(self, path, progress=False):
        self.path = str(path)
        self.progress = progress
        self.events = 0
        self.truncated_at = None
        self.why = None  # what is wrong at truncated_at
        if not os.path.lexists(self.path):
            raise InputError(f"{self.path}: no such file")
        with os.fdopen(input_files.open_regular(self.path, "log file"), "rb") as f:
            self.size = os.fstat(f.fileno()).st_size
            head = f.read(4)
        if self.size == 0:
            raise InputError(f"{self.path}: empty file, not an LCM log")
        if head != LCM_SYNC:
            raise InputError(f"{self.path}: not an LCM log (no event sync word at byte 0)")

    def __iter__(self):
        log = LcmLog(self.path)
        self.size = log.size
        shown = time.monotonic()
        try:
            for event in log:
                self.events += 1
                if self.progress and self.events % 65536 == 0 and time.monotonic() - shown > 0.5:
                    shown = time.monotonic()
                    print(
                        f"\r  {self.events / log.events:6.1%} of {self.path}",
                        end="",
                        file=sys.stderr,
                    )
                yield event
        finally:
            if self.progress:
                print("\r" + " " * (len(self.path) + 14) + "\r", end="", file=sys.stderr)
        self.truncated_at, self.why = log.truncated_at, log.why
