"""The event headers of an LCM log, checked in one pass before lcm's reader opens the file.

lcm.EventLog believes the lengths a header claims: a data length past the end of the file
(2^31 - 1, say) crashes it with SIGSEGV. An event is the sync word, its number and timestamp
(8 bytes each), the channel's and the data's lengths (big-endian uint32), the channel, the data.

The walk is vectorised: every sync word in the file is found with numpy, and where each one's
lengths lead to the next the events run on; only the places where they do not (a sync word
inside some data, or the first bad header) are followed one by one.
"""

import mmap
import os
from dataclasses import dataclass, field

import numpy as np

from omnitrack import input_files
from omnitrack.logs import native
from omnitrack.logs.log_head import HEADER, HEADER_BYTES, MAX_CHANNEL, MAX_DATA, SYNC  # noqa: F401

_SYNC_BYTES = SYNC.to_bytes(4, "big")
_NONE = np.zeros(0, dtype=np.int64)
CHUNK = 1 << 22  # bytes searched for the sync word at a time: small temporaries


@dataclass(frozen=True)
class Walk:
    """events: the sound events from the start of the file; end: where they end (the file's
    size when every event is sound, else the offset of the first bad one); why: what is wrong
    there, or None; last: where the last sound event begins."""

    events: int
    end: int
    size: int
    why: str | None = None
    last: int = 0
    # lcm drops an event followed by four bytes that are not a sync word (a stray line on
    # stderr, and one event fewer): the last sound event is then read with read_event
    lcm_drops_last: bool = False
    # the sound events in order: their offsets, channel lengths and data lengths (int64)
    starts: np.ndarray = field(default_factory=lambda: _NONE)
    channel_lens: np.ndarray = field(default_factory=lambda: _NONE)
    data_lens: np.ndarray = field(default_factory=lambda: _NONE)
    # the compiled walk reads their numbers and timestamps too (None: read them on demand)
    eventnums: np.ndarray | None = None
    utimes: np.ndarray | None = None
    heads: np.ndarray | None = None  # (events, native.HEAD_BYTES): each data's first bytes
    names: tuple | None = None  # (ids, firsts): the events' channels numbered, as native's


def walk(path) -> Walk:
    mapped = map_file(path)
    if len(mapped) < HEADER_BYTES:
        return Walk(0, 0, len(mapped), _not_a_header(len(mapped), 0))
    # the mapping closes once the arrays over it are gone
    return walk_mapped(mapped)


def map_file(path) -> mmap.mmap | bytes:
    """The bytes of a log, mapped read-only (an empty file as b"", which mmap refuses)."""
    with os.fdopen(input_files.open_regular(path, "log file"), "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size == 0:
            return b""
        # mapped in whole up front: a fault per page would cost more than the walk
        flags = mmap.MAP_PRIVATE | getattr(mmap, "MAP_POPULATE", 0)
        return mmap.mmap(f.fileno(), size, flags=flags, prot=mmap.PROT_READ)


def walk_mapped(mapped) -> Walk:
    """The walk over a log's mapped bytes: compiled where the build made it, else with numpy."""
    size = len(mapped)
    if size < HEADER_BYTES:
        return Walk(0, 0, size, _not_a_header(size, 0))
    b = np.frombuffer(mapped, dtype=np.uint8)
    compiled = native.walk(b, MAX_CHANNEL, MAX_DATA)
    if compiled is not None:
        return _native(b, size, *compiled)
    # the big-endian uint32 at every byte offset, unaligned: one gather reads a length
    u32 = np.ndarray(shape=(size - 3,), dtype=">u4", buffer=mapped, strides=(1,))
    starts = _sync_words(b, u32, size)
    # as int64, so that the sums cannot overflow
    channel, data = u32[starts + 20].astype(np.int64), u32[starts + 24].astype(np.int64)
    ends = starts + HEADER_BYTES + channel + data
    sound = (channel >= 1) & (channel <= MAX_CHANNEL) & (data <= MAX_DATA) & (ends <= size)
    linked = sound.copy()
    linked[:-1] &= ends[:-1] == starts[1:]
    linked[-1:] = False
    breaks = np.flatnonzero(~linked)  # the last start is always one
    events, offset, last = 0, 0, 0
    runs: list[tuple[int, int]] = []  # (i, k): starts[i:k] are sound events, in order

    def found(events: int, end: int, why: str | None, last: int, drops: bool = False) -> Walk:
        index = np.concatenate([np.arange(i, k) for i, k in runs]) if runs else _NONE
        sound_starts = starts[index].astype(np.int64)
        return Walk(events, end, size, why, last, drops, sound_starts, channel[index], data[index])

    while True:
        i = int(np.searchsorted(starts, offset))
        if i == len(starts) or starts[i] != offset:
            drops = events > 0 and offset + 4 <= size and int(u32[offset]) != SYNC
            why = _not_a_header(size, offset)
            return found(events, offset, why, last, drops)
        k = int(breaks[np.searchsorted(breaks, i)])
        events += k - i  # i .. k-1: sound, each ending where the next begins
        last = int(starts[k - 1]) if k > i else last
        offset = int(starts[k])
        if not sound[k]:
            runs.append((i, k))
            why = _bad_lengths(int(channel[k]), int(data[k]), bool(ends[k] <= size))
            return found(events, offset, why, last)
        runs.append((i, k + 1))
        events, offset, last = events + 1, int(ends[k]), offset
        if offset == size:
            return found(events, size, None, last)


def _native(b, size, stop, events, end, last, bad, arrays, heads, names) -> Walk:
    starts, channel, data, eventnums, utimes = arrays
    drops = False
    if stop == native.STOP_END:
        why = None
    elif stop == native.STOP_BAD_LENGTHS:
        ch, dl = bad
        why = _bad_lengths(ch, dl, end + HEADER_BYTES + ch + dl <= size)
    else:
        why = _not_a_header(size, end)
        # as the numpy walk has it: four more bytes that are no sync word after sound events
        drops = events > 0 and end + 4 <= size and bytes(b[end : end + 4]) != _SYNC_BYTES
    return Walk(
        events, end, size, why, last, drops, starts, channel, data, eventnums, utimes, heads, names
    )


def _sync_words(b: np.ndarray, u32: np.ndarray, size: int) -> np.ndarray:
    """The offsets of every sync word with a whole header after it, in order: its first byte
    found in the bytes (faster than comparing unaligned words), then the whole word."""
    last = size - HEADER_BYTES
    found = []
    for lo in range(0, last + 1, CHUNK):
        at = np.flatnonzero(b[lo : min(lo + CHUNK, last + 1)] == SYNC >> 24) + lo
        found.append(at[u32[at] == SYNC])
    return np.concatenate(found)


def _not_a_header(size: int, offset: int) -> str:
    if offset + HEADER_BYTES > size:
        return "the file ends inside its header"
    return "no sync word"


def _bad_lengths(channel: int, data: int, fits: bool) -> str:
    if not 1 <= channel <= MAX_CHANNEL:
        return f"a channel length of {channel}, not 1 to {MAX_CHANNEL}"
    if not fits:
        return f"a data length of {data}, past the end of the file"
    return f"a data length of {data}, over {MAX_DATA}"
