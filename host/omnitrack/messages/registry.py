"""Message types of hil/msg, matched by the 8-byte fingerprint that opens every LCM message."""

import numpy as np

from omnitrack.messages import lcmtypes


class MessageType:
    """One lcm-gen type: its decoder and how to flatten a message into named columns."""

    def __init__(self, cls):
        self.cls = cls
        self.name = cls.__name__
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
        return self.cls.decode(data)

    def columns(self, msg=None):
        names = []
        for name, _, dims in self.fields:
            if dims is None:
                names.append(name)
            elif all(isinstance(d, int) for d in dims):
                names.extend(f"{name}_{'_'.join(map(str, i))}" for i in np.ndindex(*dims))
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
                values.extend(np.asarray(value).ravel().tolist())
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
