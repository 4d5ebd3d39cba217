"""`omnitrack log export --format mcap`: a run's log as one MCAP file that Foxglove and
PlotJuggler open without plugins: every channel with a JSON schema and JSON messages, µs
timestamps, and the robot's true, estimated and desired poses also as foxglove.PoseInFrame.

The source is an LCM log (decoded with the types of hil/msg; a channel of no known type as its
raw bytes, base64), or a CAN log (candump, ASC or BLF, read as `log info` reads it and decoded
with the DBC): every channel that `log info` lists is a topic. NaN, which JSON has not, becomes
null.
"""

import base64
import json
import math
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from omnitrack.atomic_files import atomic_outputs
from omnitrack.logs.can_log import CanEvents, is_can_log
from omnitrack.logs.malformed import Malformed
from omnitrack.logs.reader import LogEvents
from omnitrack.messages import can_frames
from omnitrack.messages.registry import MalformedMessage, MessageType, known_types

POSE_SCHEMA = "foxglove.PoseInFrame"
RAW_SCHEMA = "omnitrack.raw"  # a message of no known type: its bytes
# (source type, field, topic) of the poses drawn as paths
POSES = (
    ("plant_state_t", "x", "/pose/true"),
    ("telemetry_t", "x_est", "/pose/estimate"),
    ("telemetry_t", "x_d", "/pose/desired"),
)
_JSON_TYPES = {"double": "number", "float": "number", "boolean": "boolean", "string": "string"}


def _clean(value):
    """JSON-able copy: NaN and infinities as null, tuples and arrays as lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, bytes):
        return list(value)
    return value


def lcm_schema(mtype) -> dict:
    props = {}
    for name, typename, dims in mtype.fields:
        leaf: dict[str, Any] = {"type": _JSON_TYPES.get(typename, "integer")}
        if typename in ("double", "float"):
            leaf = {"type": ["number", "null"]}
        for _ in dims or ():
            leaf = {"type": "array", "items": leaf}
        props[name] = leaf
    return {"type": "object", "title": f"omnitrack.{mtype.name}", "properties": props}


def can_schema(db, name: str) -> dict:
    m = db.get_message_by_name(name)
    return {
        "type": "object",
        "title": f"omnitrack_can.{name}",
        "properties": {s.name: {"type": "integer"} for s in m.signals},
    }


def pose_schema() -> dict:
    vec = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
    quat = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
    return {
        "type": "object",
        "title": POSE_SCHEMA,
        "properties": {
            "timestamp": {
                "type": "object",
                "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
            },
            "frame_id": {"type": "string"},
            "pose": {"type": "object", "properties": {"position": vec, "orientation": quat}},
        },
    }


def pose_message(utime_us: int, pose) -> dict | None:
    x, y, th = pose
    if not all(math.isfinite(v) for v in (x, y, th)):
        return None
    return {
        "timestamp": {"sec": utime_us // 1_000_000, "nsec": (utime_us % 1_000_000) * 1000},
        "frame_id": "world",
        "pose": {
            "position": {"x": x, "y": y, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(th / 2), "w": math.cos(th / 2)},
        },
    }


def raw_schema() -> dict:
    return {
        "type": "object",
        "title": RAW_SCHEMA,
        "properties": {"data": {"type": "string", "contentEncoding": "base64"}},
    }


def _fits(ns: int) -> bool:
    return 0 <= ns < 2**64  # MCAP's times are uint64 nanoseconds


class _Out:
    """Channels registered on first sight, schemas once per name; message counts per topic."""

    def __init__(self, writer: Writer):
        self.w = writer
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}

    def channel(self, topic: str, schema_name: str, schema) -> int:
        """schema: a function giving the JSON schema, called once per schema name."""
        if topic not in self.channels:
            if schema_name not in self.schemas:
                self.schemas[schema_name] = self.w.register_schema(
                    name=schema_name, encoding="jsonschema", data=json.dumps(schema()).encode()
                )
            self.channels[topic] = self.w.register_channel(
                topic=topic, message_encoding="json", schema_id=self.schemas[schema_name]
            )
            self.counts[topic] = 0
        return self.channels[topic]

    def write(self, topic: str, message: dict, log_ns: int, pub_ns: int) -> None:
        self.w.add_message(
            self.channels[topic],
            log_time=log_ns,
            publish_time=pub_ns,
            data=json.dumps(message, allow_nan=False).encode(),
        )
        self.counts[topic] += 1


def _from_lcm(events: LogEvents, out: _Out, warn) -> bool:
    """Every channel: decoded with the type of its first message, or as raw bytes when no type
    of hil/msg has its fingerprint. Returns whether the log was damaged."""
    types = known_types()
    malformed = Malformed(events.path)
    typed: dict[str, MessageType | None] = {}
    untimed = 0
    for event in events:
        if event.channel not in typed:
            mtype = typed[event.channel] = types.get(event.data[:8])
            if mtype is None:
                warn(
                    f"warning: {events.path}: channel {event.channel} has an unknown type; "
                    f"written as raw bytes ({RAW_SCHEMA})"
                )
                out.channel(event.channel, RAW_SCHEMA, raw_schema)
            else:
                out.channel(event.channel, f"omnitrack.{mtype.name}", lambda m=mtype: lcm_schema(m))
        mtype = typed[event.channel]
        log_ns = event.timestamp * 1000
        if not _fits(log_ns):
            untimed += 1
            continue
        if mtype is None:
            out.write(
                event.channel, {"data": base64.b64encode(event.data).decode()}, log_ns, log_ns
            )
            continue
        try:
            msg = mtype.decode(event.data)
        except MalformedMessage:
            malformed.add(event.channel)
            continue
        record = {name: _clean(getattr(msg, name)) for name, _, _ in mtype.fields}
        pub_ns = msg.utime * 1000 if mtype.has_seq and _fits(msg.utime * 1000) else log_ns
        out.write(event.channel, record, log_ns, pub_ns)
        for type_name, field, topic in POSES:
            if mtype.name == type_name and _fits(msg.utime * 1000):
                pose = pose_message(msg.utime, getattr(msg, field))
                if pose is not None:
                    out.channel(topic, POSE_SCHEMA, pose_schema)
                    out.write(topic, pose, log_ns, pub_ns)
    if malformed.warning():
        warn(malformed.warning())
    if untimed:
        warn(
            f"warning: {events.path}: {untimed} events at a log time MCAP cannot hold "
            "(before 1970, or after 2554); skipped"
        )
    if events.warning():
        warn(events.warning())
    return events.truncated_at is not None


def _from_can(events: CanEvents, out: _Out, warn) -> bool:
    """Every channel that `log info` lists: the same reader, the same CRC checks under the
    session of the run.lcmlog beside the log. Returns whether the log was damaged."""
    db = can_frames.database()
    for t_us, channel, name, signals in events:
        if channel not in out.channels:
            out.channel(channel, f"omnitrack_can.{name}", lambda n=name: can_schema(db, n))
        out.write(channel, signals, t_us * 1000, t_us * 1000)
    for line in events.warnings():
        warn(line)
    return events.damage is not None


def export_mcap(path, out_file, progress=False, warn=print) -> tuple[dict, bool]:
    """Writes out_file (atomically); returns ({topic: messages}, whether the log was damaged:
    read up to a cut, which a warning names)."""
    path = Path(path)
    # the log is opened and checked before the temporary output exists
    source: CanEvents | LogEvents
    source = CanEvents(path) if is_can_log(path) else LogEvents(str(path), progress=progress)
    with atomic_outputs([str(out_file)]) as (tmp,):
        with open(tmp, "wb") as f:
            writer = Writer(f, compression=CompressionType.ZSTD)
            writer.start(profile="", library="omnitrack")
            out = _Out(writer)
            if isinstance(source, CanEvents):
                damaged = _from_can(source, out, warn)
            else:
                damaged = _from_lcm(source, out, warn)
            writer.finish()
    return out.counts, damaged
