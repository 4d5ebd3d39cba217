"""LCM logs read at memory speed: the file mapped read-only, every event header checked in one
vectorised pass (logs/headers.py), and the messages of a fixed-size type gathered into one numpy
structured array (messages/lcmtypes.record_dtype) instead of decoded one by one.

Nothing is allocated from a length in the file before the walk has checked it against the
file's size. A message is one of its type only if its body has exactly the type's length and
opens with its fingerprint; variable-length types (PATH, BENCH, RUN) are decoded by lcm-gen's
decoder after that check (messages/registry.decode_exact). lcm's own reader stays in the tests,
as the reference these events must equal.
"""

import functools
import os
from typing import NamedTuple

import numpy as np

from omnitrack.errors import DamagedLogError, InputError
from omnitrack.logs import headers, native
from omnitrack.messages import lcmtypes
from omnitrack.messages.registry import MessageType

FEW = 32  # distinct channel names told apart one by one; more are sorted


class Event(NamedTuple):
    """One event, as lcm.Event has it."""

    eventnum: int
    timestamp: int
    channel: str
    data: bytes


def _same_bytes(words: list):
    """(inverse, first): which distinct name each row of `words` is, and the row where each
    first appears, through one 64-bit hash of the words; (None, None) if two distinct names
    share a hash (every row is checked against its name's first row)."""
    h = np.zeros(len(words[0]), dtype=np.uint64)
    for w in words:
        h = (h ^ w.astype(np.uint64)) * np.uint64(0x9E3779B97F4A7C15)  # wraps: a hash
    inverse, first = _few_distinct(h)
    if inverse is None:
        _, first, inverse = np.unique(h, return_index=True, return_inverse=True)
        inverse = inverse.ravel()
    for w in words:
        if not np.array_equal(w, w[first[inverse]]):
            return None, None
    return inverse, first


def _few_distinct(h: np.ndarray, most: int = FEW):
    """np.unique's (inverse, first) of h for an array of at most `most` distinct values (a
    log's channels), by one comparison per value instead of a sort; (None, None) for more."""
    inverse = np.full(len(h), -1, dtype=np.int64)
    values: list = []
    first: list[int] = []
    left = np.arange(len(h))
    while len(left):
        if len(values) == most:
            return None, None
        v = h[left[0]]
        values.append(v)
        same = h[left] == v
        inverse[left[same]] = len(first)
        first.append(int(left[0]))
        left = left[~same]
    # numbered in the order of the values, as np.unique numbers them
    order = np.argsort(np.array(values, dtype=np.uint64), kind="stable")
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return rank[inverse], np.array(first, dtype=np.int64)[order]


class Stops:
    """Where a log's reading stopped short, told in one line: for a reader with path, size,
    events (read), truncated_at (a byte offset, or None) and why."""

    path: str
    size: int
    events: int
    truncated_at: int | None
    why: str | None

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


class LcmLog(Stops):
    """The sound events of a log, as arrays in file order. After a bad event header, or a
    channel name that is not UTF-8, the log ends there: truncated_at is that byte offset and
    `why` what is wrong (None when the log ended cleanly)."""

    def __init__(self, path, data=None):
        """The log at `path`, mapped; or, given `data` (bytes), the log those bytes hold, with
        `path` naming it in messages."""
        self.path = str(path)
        if data is None and not os.path.lexists(self.path):
            raise InputError(f"{self.path}: no such file")
        # map_file refuses what is no regular file
        self._buf = headers.map_file(path) if data is None else data
        self.size = len(self._buf)
        if self.size == 0:
            raise InputError(f"{self.path}: empty file, not an LCM log")
        if self.size < 4 or bytes(self._buf[:4]) != headers.SYNC.to_bytes(4, "big"):
            raise InputError(f"{self.path}: not an LCM log (no event sync word at byte 0)")
        walk = headers.walk_mapped(self._buf)
        if walk.events == 0:
            where = self._where(walk.end, walk.why)
            raise DamagedLogError(f"{self.path}: not an LCM log (no complete event): {where}")
        self.truncated_at = None if walk.why is None else walk.end
        self.why = walk.why
        self._u8 = np.frombuffer(self._buf, dtype=np.uint8)
        starts = self._starts = walk.starts
        channel_len, self.data_len = walk.channel_lens, walk.data_lens
        self.data_at = starts + headers.HEADER_BYTES + channel_len
        self._heads = walk.heads  # the compiled walk's copy of each data's first bytes, or None
        if walk.eventnums is not None and walk.utimes is not None:  # the compiled walk's
            self.eventnum, self.timestamp = walk.eventnums, walk.utimes
        ids, keys, first = self._channel_names(starts, channel_len, walk.names)
        self.channels: list[str] = []  # the channel names, in order of appearance
        for key, at in zip(keys, first):
            try:
                self.channels.append(key.decode("utf-8"))
            except UnicodeDecodeError:
                # lcm's reader stops there: so does the log
                why = "a channel name that is not UTF-8"
                if at == 0:
                    raise DamagedLogError(
                        f"{self.path}: not an LCM log: {self._where(0, why)}"
                    ) from None
                self.truncated_at, self.why = int(starts[at]), why
                ids, self._starts = ids[:at], starts[:at]
                for name in ("eventnum", "timestamp", "_heads"):
                    if self.__dict__.get(name) is not None:
                        self.__dict__[name] = self.__dict__[name][:at]
                self.data_len, self.data_at = self.data_len[:at], self.data_at[:at]
                break
        self.channel_id = ids
        self.events = len(ids)

    @functools.cached_property
    def eventnum(self) -> np.ndarray:
        return self._gather(">i8", self._starts + 4)

    @functools.cached_property
    def timestamp(self) -> np.ndarray:
        """The logger's clock of each event, in microseconds."""
        return self._gather(">i8", self._starts + 12)

    def timestamps(self, which: np.ndarray) -> np.ndarray:
        """The timestamps of the events `which` alone."""
        return self._gather(">i8", self._starts[which] + 12)

    def _gather(self, dtype: str, at: np.ndarray) -> np.ndarray:
        """The big-endian numbers at byte offsets `at`, unaligned (all inside the file)."""
        compiled = native.gather(self._u8, dtype, at)
        if compiled is not None:
            return compiled
        width = np.dtype(dtype).itemsize
        view = np.ndarray((self.size - width + 1,), dtype=dtype, buffer=self._buf, strides=(1,))
        return view[at]

    def _rows(self, at: np.ndarray, width: int) -> np.ndarray:
        """The `width` bytes at each offset of `at` (each row inside the file), one row each:
        gathered as rows of a view that starts a row at every byte."""
        if width == 0 or self.size < width:
            return np.zeros((len(at), width), dtype=np.uint8)
        view = np.lib.stride_tricks.as_strided(
            self._u8, shape=(self.size - width + 1, width), strides=(1, 1), writeable=False
        )
        return view[at]

    def _channel_names(self, starts, channel_len, named=None):
        """Each event's channel as an index into the distinct names, numbered in order of first
        appearance; the names' bytes; and the event where each first appears."""
        if named is not None:  # compiled: already numbered in order of first appearance
            ids, firsts = named
            keys_in_order = [
                bytes(self._buf[a : a + w])
                for a, w in zip(
                    (starts[firsts] + headers.HEADER_BYTES).tolist(), channel_len[firsts].tolist()
                )
            ]
            return ids, keys_in_order, firsts.tolist()
        ids = np.empty(len(starts), dtype=np.int64)
        keys: list[bytes] = []  # per distinct name, in no order yet
        first: list[int] = []
        for width in np.unique(channel_len).tolist():
            which = np.flatnonzero(channel_len == width)
            at = starts[which] + headers.HEADER_BYTES
            inverse, reps = _same_bytes(self._name_words(at, width))
            if inverse is None:  # two names with one hash: told apart byte by byte
                rows = self._rows(at, width).view(np.dtype((np.void, width))).ravel()
                _, reps, inverse = np.unique(rows, return_index=True, return_inverse=True)
            ids[which] = inverse.ravel() + len(keys)
            keys += [bytes(self._buf[a : a + width]) for a in at[reps].tolist()]
            first += which[reps].tolist()
        order = np.argsort(first, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        return rank[ids], [keys[k] for k in order], [first[k] for k in order]

    def _name_words(self, at: np.ndarray, width: int) -> list:
        """The names of `width` bytes at `at` as big-endian 64-bit words: whole words, then the
        last width % 8 bytes, read as the word that ends with them and masked (the bytes before
        a name are its header's, inside the file)."""
        words = [self._gather(">u8", at + 8 * j) for j in range(width // 8)]
        if width % 8:
            mask = np.uint64((1 << (8 * (width % 8))) - 1)
            words.append(self._gather(">u8", at + width - 8) & mask)
        return words

    def data(self, i: int) -> bytes:
        at = int(self.data_at[i])
        return bytes(self._buf[at : at + int(self.data_len[i])])

    def __iter__(self):
        """Every event, in file order."""
        names = self.channels
        for i, (num, t, c) in enumerate(
            zip(self.eventnum.tolist(), self.timestamp.tolist(), self.channel_id.tolist())
        ):
            yield Event(num, t, names[c], self.data(i))

    def on_channel(self, name: str) -> np.ndarray:
        """The indices of the events on channel `name`, in order."""
        try:
            return np.flatnonzero(self.channel_id == self.channels.index(name))
        except ValueError:
            return np.zeros(0, dtype=np.int64)

    def fingerprints(self, which: np.ndarray) -> np.ndarray:
        """The first 8 bytes of each event's data as an unsigned integer; 0 where the data is
        shorter (no lcm fingerprint is 0)."""
        if self._heads is not None:
            out = self._head(which, 0, ">u8")
            out[self.data_len[which] < 8] = 0  # the head's zeros would not fill it
            return out
        out = np.zeros(len(which), dtype=np.uint64)
        long_enough = self.data_len[which] >= 8
        out[long_enough] = self._gather(">u8", self.data_at[which][long_enough])
        return out

    def _head(self, which: np.ndarray, offset: int, dtype: str) -> np.ndarray:
        """The numbers at `offset` in the data of the events `which`, from the walk's heads."""
        dt = np.dtype(dtype)
        h = self._heads
        assert h is not None  # the callers ask only where the walk kept heads
        column = np.ndarray((h.shape[0],), dtype=dt, buffer=h, offset=offset, strides=(h.shape[1],))
        return column[which].astype(dt.newbyteorder("="))

    def fixed(self, which: np.ndarray, cls):
        """(messages, well-formed): of the events `which`, those whose body is exactly one
        message of the fixed-size type `cls`, as one structured array; and the boolean mask of
        them over `which`."""
        dtype = lcmtypes.record_dtype(cls)
        ok = self.well_formed(which, MessageType(cls))
        at = self.data_at[which][ok]
        if self.size < dtype.itemsize:
            return np.zeros(0, dtype=dtype), ok
        if len(at) > 1:
            # A bench's log comes round in turns of the same events, so one type's messages lie
            # evenly spaced: a strided view of the file is their array, with nothing copied.
            spacing = int(at[1] - at[0])
            if spacing >= dtype.itemsize and bool(np.all(np.diff(at) == spacing)):
                view = np.ndarray((len(at),), dtype, self._buf, int(at[0]), (spacing,))
                return view, ok
        compiled = native.gather_rows(self._u8, dtype, at)
        if compiled is not None:
            return compiled, ok
        # a record starting at every byte: one gather copies each message whole
        view = np.ndarray((self.size - dtype.itemsize + 1,), dtype, self._buf, 0, (1,))
        return view[at], ok

    def well_formed(self, which: np.ndarray, mtype) -> np.ndarray:
        """The mask of the events `which` whose body is exactly one message of `mtype` (a
        registry.MessageType): by length and fingerprint for a fixed-size type, else by
        lcm-gen's decoder, whose reads the body's length bounds."""
        if mtype.size is not None:
            fingerprint = np.uint64(int.from_bytes(mtype.fingerprint, "big"))
            return (self.data_len[which] == mtype.size) & (self.fingerprints(which) == fingerprint)
        return np.array([mtype.well_formed(self.data(i)) for i in which.tolist()], dtype=bool)

    def field(self, which: np.ndarray, offset: int, dtype: str) -> np.ndarray:
        """The big-endian number at `offset` in the body of each event of `which`, whose body
        must be long enough (well_formed)."""
        if self._heads is not None and offset + np.dtype(dtype).itemsize <= self._heads.shape[1]:
            return self._head(which, offset, dtype)
        return self._gather(dtype, self.data_at[which] + offset)
