"""An LCM log's event format, and the bench's message at the head of a log, read event by event
with struct: what the replay needs to start (logs/replay_process.py), read before numpy and the
scoring's modules load. The whole log's reading (logs/lcmlog.py, logs/run_record.py) is the one
that counts.

An event: sync word 0xEDA1DA01, event number and timestamp (int64), channel and data lengths
(uint32), the channel, the data; all big-endian."""

import struct
from typing import Any

from omnitrack.messages import lcmtypes
from omnitrack.messages.registry import MalformedMessage, decode_exact

SYNC = 0xEDA1DA01
HEADER = struct.Struct(">IqqII")
HEADER_BYTES = HEADER.size
MAX_CHANNEL = 256  # bytes of a channel name; lcm refuses an empty one, printing a line of its own
# lcm keeps the data length in an int32 and allocates a byte more; a log over 2 GiB has room
MAX_DATA = 2**31 - 2
PEEK_BYTES = 1 << 20  # a bench's log has its bench_info_t within its first events


def prefix_of(channel: str) -> str | None:
    """The run's channel prefix of its bench_info_t's channel (<prefix>BENCH), or None."""
    return channel[: -len("BENCH")] if channel.endswith("BENCH") and channel != "BENCH" else None


def peek_info(path) -> tuple[Any, str | None] | None:
    """(the first well-formed bench_info_t in the first PEEK_BYTES of the log at `path`, the
    run's channel prefix), or None: what a caller needs before the whole log is read (the
    replay). The events are read as lcmlog.LcmLog reads them, up to the first unsound one.
    (lcm's own reader is not asked: a length field of 2^31 crashes it.)"""
    try:
        with open(path, "rb") as f:
            head = f.read(PEEK_BYTES)
    except OSError:
        return None
    bench = lcmtypes.load().bench_info_t
    fingerprint = bench._get_packed_fingerprint()
    at = 0
    while at + HEADER_BYTES <= len(head):
        sync, _, _, channel_len, data_len = HEADER.unpack_from(head, at)
        if sync != SYNC or not 1 <= channel_len <= MAX_CHANNEL or data_len > MAX_DATA:
            return None
        data_at = at + HEADER_BYTES + channel_len
        end = data_at + data_len
        if end > len(head):
            return None  # past the head: the whole log's reading decides
        try:
            channel = head[at + HEADER_BYTES : data_at].decode("utf-8")
        except UnicodeDecodeError:
            return None  # the log ends there
        if head.startswith(fingerprint, data_at):
            try:
                return decode_exact(bench, head[data_at:end]), prefix_of(channel)
            except MalformedMessage:
                pass
        at = end
    return None
