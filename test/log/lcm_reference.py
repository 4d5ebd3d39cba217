"""The reference reader of the log tests: lcm's own, lcm.EventLog, streaming the events of an
LCM log, with where and why it stopped. omnitrack's reader (omnitrack.logs.lcmlog) must give
the same events in the same order.

Every event header is checked first (omnitrack.logs.headers), and lcm reads only the sound
events before the first bad one: lcm trusts a header's lengths, and crashes on one that claims
more than the file holds.
"""

import sys
import time

import lcm

from omnitrack.errors import DamagedLogError
from omnitrack.logs import headers
from omnitrack.logs.reader import LogEvents


def read_event(path, offset: int) -> tuple[int, int, bytes, bytes]:
    """The event number, timestamp, channel and data of the sound event at `offset`."""
    with open(path, "rb") as f:
        f.seek(offset)
        _, number, timestamp, channel, data = headers.HEADER.unpack(f.read(headers.HEADER_BYTES))
        return number, timestamp, f.read(channel), f.read(data)


class LcmEvents(LogEvents):
    """LogEvents with lcm's reader under it: the same checks of the path, the same report of
    where it stopped."""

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
