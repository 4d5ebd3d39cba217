"""Streams the events of an LCM log with lcm.EventLog, and says where and why it stopped.

lcm.EventLog stops quietly at a truncated or corrupt event; comparing its position with the
file size after the last event tells a clean end from a truncated one.
"""

import os
import sys
import time

import lcm

from omnitrack.errors import InputError

LCM_SYNC = bytes.fromhex("EDA1DA01")  # the word that opens every event of an LCM log
# sync word, event number, timestamp, channel length, data length
EVENT_HEADER_BYTES = 4 + 8 + 8 + 4 + 4


class LogEvents:
    """Iterate once over the events of a log. After the loop, truncated_at is the byte offset
    where reading stopped short of the end of the file, or None when the log ended cleanly."""

    def __init__(self, path, progress=False):
        self.path = str(path)
        self.progress = progress
        self.events = 0
        self.truncated_at = None
        try:
            self.size = os.path.getsize(self.path)
            with open(self.path, "rb") as f:
                head = f.read(4)
        except FileNotFoundError:
            raise InputError(f"{self.path}: no such file") from None
        except OSError as exc:
            raise InputError(f"{self.path}: cannot read: {exc.strerror}") from None
        if self.size == 0:
            raise InputError(f"{self.path}: empty file, not an LCM log")
        if head != LCM_SYNC:
            raise InputError(f"{self.path}: not an LCM log (no event sync word at byte 0)")

    def __iter__(self):
        log = lcm.EventLog(self.path, "r")
        shown = time.monotonic()
        position = 0  # end of the last complete event
        try:
            while True:
                event = log.read_next_event()
                if event is None:
                    break
                # counted from the events themselves: lcm's tell() may stand past a partial header
                position += EVENT_HEADER_BYTES + len(event.channel.encode()) + len(event.data)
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
        if self.events == 0:
            raise InputError(f"{self.path}: not an LCM log (no complete event)")
        if position < self.size:
            self.truncated_at = position

    def warning(self):
        """The one-line warning for a log that stopped early, or None."""
        if self.truncated_at is None:
            return None
        return (
            f"warning: {self.path}: truncated or corrupt event at byte {self.truncated_at} "
            f"of {self.size}; read {self.events} complete events before it"
        )
