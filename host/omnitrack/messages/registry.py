"""Message types of hil/msg, matched by the 8-byte fingerprint that opens every LCM message."""

import numpy as np

from omnitrack.messages import lcmtypes


class MessageType:
    """One lcm-gen type: its decoder and how to flatten a message into named columns."""

    def __init__(self, cls):
        self.cls = cls
        self.name = cls.__name__
        self.fields = list(zip(cls.__slots__, cls.__typenames__, cls.__dimensions__))
        # our messages open with int64 utime then int32 seq: seq sits at bytes 16..20
        self.has_seq = [f[:2] for f in self.fields[:2]] == [
            ("utime", "int64_t"),
            ("seq", "int32_t"),
        ]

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
