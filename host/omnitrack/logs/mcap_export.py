"""`omnitrack log export --format mcap`: a run's log as one MCAP file that Foxglove and
PlotJuggler open without plugins: every channel with a JSON schema and JSON messages, µs
timestamps, and the robot's true, estimated and desired poses also as foxglove.PoseInFrame.

The source is an LCM log (decoded with the types of hil/msg), or a CAN log (candump, ASC or BLF,
read by python-can and decoded with the DBC). NaN, which JSON has not, becomes null.
"""

import json
import math
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from omnitrack.atomic_files import atomic_outputs
from omnitrack.errors import InputError
from omnitrack.logs.reader import LogEvents
from omnitrack.messages import can_frames
from omnitrack.messages.registry import known_types

CAN_SUFFIXES = (".log", ".asc", ".blf")
POSE_SCHEMA = "foxglove.PoseInFrame"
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


class _Out:
    """Channels registered on first use; message counts per topic."""

    def __init__(self, writer: Writer):
        self.w = writer
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}

    def write(self, topic: str, schema_name: str, schema, message: dict, log_ns: int, pub_ns: int):
        """schema: a function giving the JSON schema, called once per schema name."""
        if topic not in self.channels:
            if schema_name not in self.schemas:
                self.schemas[schema_name] = self.w.register_schema(
                    name=schema_name, encoding="jsonschema", data=json.dumps(schema()).encode()
                )
            self.channels[topic] = self.w.register_channel(
                topic=topic, message_encoding="json", schema_id=self.schemas[schema_name]
            )
        self.w.add_message(
            self.channels[topic],
            log_time=log_ns,
            publish_time=pub_ns,
            data=json.dumps(message, allow_nan=False).encode(),
        )
        self.counts[topic] = self.counts.get(topic, 0) + 1


def _from_lcm(path, out: _Out, progress: bool, warn):
    types = known_types()
    events = LogEvents(path, progress=progress)
    skipped = set()
    for event in events:
        mtype = types.get(event.data[:8])
        if mtype is None:
            if event.channel not in skipped:
                skipped.add(event.channel)
                warn(f"warning: {path}: channel {event.channel} has an unknown type; skipped")
            continue
        msg = mtype.decode(event.data)
        record = {name: _clean(getattr(msg, name)) for name, _, _ in mtype.fields}
        log_ns = event.timestamp * 1000
        pub_ns = msg.utime * 1000 if mtype.has_seq else log_ns
        out.write(
            event.channel,
            f"omnitrack.{mtype.name}",
            lambda m=mtype: lcm_schema(m),
            record,
            log_ns,
            pub_ns,
        )
        for type_name, field, topic in POSES:
            if mtype.name == type_name:
                pose = pose_message(msg.utime, getattr(msg, field))
                if pose is not None:
                    out.write(topic, POSE_SCHEMA, pose_schema, pose, log_ns, pub_ns)
    if events.warning():
        warn(events.warning())


def _from_can(path, out: _Out, warn):
    import can

    try:
        reader = can.LogReader(str(path))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read as a CAN log: {exc}") from None
    db = can_frames.database()
    unknown = 0
    try:
        for frame in reader:
            decoded = (
                None
                if frame.is_extended_id or frame.is_remote_frame
                else can_frames.decode(frame.arbitration_id, bytes(frame.data))
            )
            if decoded is None:
                unknown += 1
                continue
            name, node, signals = decoded
            ns = int(round(frame.timestamp * 1e6)) * 1000
            out.write(
                f"can/{node}/{name}",
                f"omnitrack_can.{name}",
                lambda n=name: can_schema(db, n),
                signals,
                ns,
                ns,
            )
    except (ValueError, IndexError) as exc:
        raise InputError(f"{path}: malformed CAN log: {exc}") from None
    if unknown:
        warn(
            f"warning: {path}: {unknown} frames not in the DBC, or with a bad length or CRC; "
            "skipped"
        )


def export_mcap(path, out_file, progress=False, warn=print) -> dict:
    """Writes out_file (atomically); returns {topic: messages}."""
    path = Path(path)
    with atomic_outputs([str(out_file)]) as (tmp,):
        with open(tmp, "wb") as f:
            writer = Writer(f, compression=CompressionType.ZSTD)
            writer.start(profile="", library="omnitrack")
            out = _Out(writer)
            if path.suffix.lower() in CAN_SUFFIXES:
                _from_can(path, out, warn)
            else:
                _from_lcm(path, out, progress, warn)
            writer.finish()
    return out.counts
