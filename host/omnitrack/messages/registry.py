"""Message types of hil/msg, matched by the 8-byte fingerprint that opens every LCM message, and
decoded only from a body of exactly their length: lcm-gen's decoders raise struct.error on a
short body and ignore bytes past the end, and a log or a bus may carry either."""

import functools
import io
import itertools
import struct

from omnitrack.messages import lcmtypes


class MalformedMessage(ValueError):
    """A body that is not one message of its type: another fingerprint, cut short, or longer."""


@functools.cache
def fixed_size(cls) -> int | None:
    """The encoded length of a type without strings or arrays sized by a field, else None."""
    try:
        return lcmtypes.record_dtype(cls).itemsize
    except ValueError:
        return None


def decode_exact(cls, data: bytes):
    """The message of type `cls` that `data` holds, all of it; MalformedMessage otherwise."""
    size = fixed_size(cls)
    if size is not None and len(data) != size:
        raise MalformedMessage(f"{len(data)} bytes, not the {size} of a {cls.__name__}")
    buf = io.BytesIO(data)
    if buf.read(8) != cls._get_packed_fingerprint():
        raise MalformedMessage(f"not a {cls.__name__} (another fingerprint)")
    try:
        # a count field far past the body fails here too: struct refuses before it allocates
        msg = cls._decode_one(buf)
    except (struct.error, ValueError, OverflowError):
        raise MalformedMessage(f"a {cls.__name__} cut short ({len(data)} bytes)") from None
    if buf.tell() != len(data):
        raise MalformedMessage(f"{len(data) - buf.tell()} bytes past the end of a {cls.__name__}")
    return msg


def _flat(value, depth: int) -> list:
    """A fixed-size array's items in row-major order (lcm-gen gives nested lists)."""
    items = list(value)
    for _ in range(depth - 1):
        items = [x for inner in items for x in inner]
    return items


class MessageType:
    """One lcm-gen type: its decoder and how to flatten a message into named columns."""

    def __init__(self, cls):
        self.cls = cls
        self.name = cls.__name__
        self.fingerprint = cls._get_packed_fingerprint()
        self.size = fixed_size(cls)
        self.fields = list(zip(cls.__slots__, cls.__typenames__, cls.__dimensions__))
        # our messages open with int64 utime, then int64 session (from when runs had one), then
        # int32 seq: seq sits at bytes 24..28 after the fingerprint, or 16..20 without a session
        head = [f[:2] for f in self.fields[:3]]
        if head[:2] == [("utime", "int64_t"), ("seq", "int32_t")]:
            self.seq_offset: int | None = 16
        elif head == [("utime", "int64_t"), ("session", "int64_t"), ("seq", "int32_t")]:
            self.seq_offset = 24
        else:
            self.seq_offset = None
        self.has_seq = self.seq_offset is not None

    def decode(self, data):
        """The message in data; MalformedMessage for a body that is not exactly one."""
        return decode_exact(self.cls, data)

    def well_formed(self, data) -> bool:
        if self.size is not None:  # most messages: told by their length alone
            return len(data) == self.size and data.startswith(self.fingerprint)
        try:
            decode_exact(self.cls, data)
        except MalformedMessage:
            return False
        return True

    def columns(self, msg=None):
        names = []
        for name, _, dims in self.fields:
            if dims is None:
                names.append(name)
            elif all(isinstance(d, int) for d in dims):
                names.extend(
                    f"{name}_{'_'.join(map(str, i))}" for i in itertools.product(*map(range, dims))
                )
            else:
                names.append(name)  # variable length: one column holding the list
        return names

    def row(self, msg):
        values = []
        for name, _, dims in self.fields:
            value = getattr(msg, name)
            if dims is None:
                values.append(value)
            elif all(isinstance(d, int) for d in dims):
                values.extend(_flat(value, len(dims)))
            else:
                values.append(str(list(value)))
        return values


def known_types() -> dict:
    """{fingerprint bytes: MessageType} for every type generated from hil/msg."""
    module = lcmtypes.load()
    types = {}
    for name in dir(module):
        cls = getattr(module, name)
        if isinstance(cls, type) and hasattr(cls, "_get_packed_fingerprint"):
            types[cls._get_packed_fingerprint()] = MessageType(cls)
    return types
