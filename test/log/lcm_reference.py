"""The reference reader of the log tests: lcm's own, lcm.EventLog, streaming the events of an
LCM log, with where and why it stopped. omnitrack's reader (omnitrack.logs.lcmlog) must give
the same events in the same order.

Every event header is checked first (omnitrack.logs.headers), and lcm reads only the sound
events before the first bad one: lcm trusts a header's lengths, and crashes on one that claims
more than the file holds.
"""

import os
import sys
import time

import lcm

from omnitrack import input_files
from omnitrack.errors import DamagedLogError, InputError
from omnitrack.logs import headers

LCM_SYNC = headers.SYNC.to_bytes(4, "big")  # the word that opens every event of an LCM log


def read_event(path, offset: int) -> tuple[int, int, bytes, bytes]:
    """The event number, timestamp, channel and data of the sound event at `offset`."""
    with open(path, "rb") as f:
        f.seek(offset)
        _, number, timestamp, channel, data = headers.HEADER.unpack(f.read(headers.HEADER_BYTES))
        return number, timestamp, f.read(channel), f.read(data)


class LcmEvents:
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
        walk = headers.walk(self.path)
        self.size = walk.size
        if walk.events == 0:
            raise DamagedLogError(
                f"{self.path}: not an LCM log (no complete event): "
                f"{self._where(walk.end, walk.why)}"
            )
        log = lcm.EventLog(self.path, "r")
        shown = time.monotonic()
        position = 0  # end of the last complete event, counted from the events read
        stopped = None  # why lcm stopped before the walk's end
        try:
            while self.events < walk.events:
                try:
                    if walk.lcm_drops_last and self.events == walk.events - 1:
                        number, utime, channel, data = read_event(self.path, walk.last)
                        event = lcm.Event(number, utime, channel.decode(), data)
                    else:
                        event = log.read_next_event()
                except UnicodeDecodeError:
                    stopped = "a channel name that is not UTF-8"
                    break
                if event is None:
                    stopped = "the file changed while it was read"
                    break
                position += headers.HEADER_BYTES + len(event.channel.encode()) + len(event.data)
                self.events += 1
                if self.progress and self.events % 65536 == 0 and time.monotonic() - shown > 0.5:
                    shown = time.monotonic()
                    print(
                        f"\r  {log.tell() / self.size:6.1%} of {self.path}", end="", file=sys.stderr
                    )
                yield event
        finally:
            log.close()
            if self.progress and self.size > 0:
                print("\r" + " " * (len(self.path) + 14) + "\r", end="", file=sys.stderr)
        if stopped is not None:
            if self.events == 0:
                raise DamagedLogError(f"{self.path}: not an LCM log: {self._where(0, stopped)}")
            self.truncated_at, self.why = position, stopped
        elif walk.why is not None:
            self.truncated_at, self.why = walk.end, walk.why

    def _where(self, offset, why):
        return f"truncated or corrupt event at byte {offset} of {self.size} ({why})"

    def warning(self):
        """The one-line warning for a log that stopped early, or None."""
        if self.truncated_at is None:
            return None
        return (
            f"warning: {self.path}: {self._where(self.truncated_at, self.why)}; "
            f"read {self.events} complete events before it"
        )
