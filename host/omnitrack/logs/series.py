"""Time series of the tracking signals, streamed from a log into compact float arrays."""

import array
from collections.abc import Callable

import numpy as np

from omnitrack.logs.malformed import Malformed
from omnitrack.logs.reader import LogEvents
from omnitrack.messages.registry import MalformedMessage, known_types

TELEMETRY_FIELDS = ("x_d", "x_est", "e", "u", "u_h", "duty")
PLANT_FIELDS = ("x",)


class Series:
    """Per channel: time (message utime, s) and 3-vectors of each field, as (N, 3) arrays."""

    def __init__(self, channel, type_name, fields):
        self.channel, self.type_name, self.fields = channel, type_name, fields
        self._t = array.array("d")
        self._v = {f: array.array("d") for f in fields}

    def add(self, msg):
        self._t.append(msg.utime / 1e6)
        for f in self.fields:
            self._v[f].extend(getattr(msg, f))

    def t(self):
        return np.frombuffer(self._t, dtype=float)

    def __getitem__(self, field):
        return np.frombuffer(self._v[field], dtype=float).reshape(-1, 3)


def collect(path, channels=None, t0=None, t1=None, progress=False, warn=None):
    """Streams the telemetry_t and plant_state_t channels (or those named) in [t0, t1]. Messages
    whose body is not one of their channel's type are skipped, and told to `warn` (if given) in
    one line."""
    types = known_types()
    wanted = {"telemetry_t": TELEMETRY_FIELDS, "plant_state_t": PLANT_FIELDS}
    events = LogEvents(path, progress=progress)
    out: dict[str, Series] = {}
    decoders: dict[str, Callable] = {}
    ignored: set[str] = set()
    malformed = Malformed(path)
    for event in events:
        s = out.get(event.channel)
        if s is None:
            if event.channel in ignored:
                continue
            mtype = types.get(event.data[:8])
            if (
                mtype is None
                or mtype.name not in wanted
                or (channels is not None and event.channel not in channels)
            ):
                ignored.add(event.channel)
                continue
            s = out[event.channel] = Series(event.channel, mtype.name, wanted[mtype.name])
            decoders[event.channel] = mtype.decode
        try:
            msg = decoders[event.channel](event.data)
        except MalformedMessage:
            malformed.add(event.channel)
            continue
        t = msg.utime / 1e6
        if (t0 is None or t >= t0) and (t1 is None or t <= t1):
            s.add(msg)
    if warn is not None and malformed.warning():
        warn(malformed.warning())
    return out, events
