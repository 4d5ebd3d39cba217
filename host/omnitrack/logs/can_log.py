"""CAN logs: candump (-L), ASC and BLF files read by python-can's readers and decoded with the
DBC, one channel per node and message (`can/<node>/<MESSAGE>`), for `omnitrack log info` and
`omnitrack log export`. Frames the DBC does not know, or with a bad length or CRC, are counted.
"""

import struct
import zlib
from collections.abc import Iterator
from pathlib import Path

from omnitrack.errors import InputError
from omnitrack.logs.reader import LogEvents
from omnitrack.messages import can_frames, lcmtypes

SUFFIXES = (".log", ".asc", ".blf")


def session_beside(path: Path) -> int | None:
    """The session of the bench run whose LCM log, run.lcmlog, sits beside the CAN log."""
    beside = path.parent / "run.lcmlog"
    if not beside.is_file():
        return None
    bench = lcmtypes.load().bench_info_t
    fingerprint = bench._get_packed_fingerprint()
    try:
        for event in LogEvents(str(beside)):
            if event.data[:8] == fingerprint:
                return bench.decode(event.data).session
    except (InputError, ValueError):
        return None
    return None


def is_can_log(path) -> bool:
    return Path(path).suffix.lower() in SUFFIXES


class CanEvents:
    """Iterate once: (time_us, channel, message name, raw signals) per decoded frame. After the
    loop, `refused` counts the frames that did not decode."""

    def __init__(self, path):
        self.path = Path(path)
        self.frames = 0
        self.refused = 0
        # The CRCs fold in the run's session, which the LCM log beside a bench run's CAN log
        # holds; without it the CRCs cannot be checked.
        self.session = session_beside(self.path)
        self.truncated_at = None
        try:
            size = self.path.stat().st_size
        except FileNotFoundError:
            raise InputError(f"{self.path}: no such file") from None
        except OSError as exc:
            raise InputError(f"{self.path}: cannot read: {exc.strerror}") from None
        if size == 0:
            raise InputError(f"{self.path}: empty file, not a CAN log")
        self.size = size

    def __iter__(self) -> Iterator[tuple[int, str, str, dict]]:
        import can

        try:
            reader = can.LogReader(str(self.path))
            for frame in reader:
                self.frames += 1
                decoded = None
                if not (frame.is_extended_id or frame.is_remote_frame or frame.is_error_frame):
                    decoded = can_frames.decode(
                        frame.arbitration_id, bytes(frame.data), self.session
                    )
                if decoded is None:
                    self.refused += 1
                    continue
                name, node, signals = decoded
                yield int(round(frame.timestamp * 1e6)), f"can/{node}/{name}", name, signals
        except (
            ValueError,
            IndexError,
            KeyError,
            OSError,
            UnicodeDecodeError,
            struct.error,
            EOFError,
            zlib.error,
        ) as exc:
            raise InputError(
                f"{self.path}: malformed CAN log after {self.frames} frames: {exc}"
            ) from None
        if self.frames == 0:
            raise InputError(f"{self.path}: no CAN frame in it")

    def warning(self):
        if self.session is None:
            return (
                f"warning: {self.path}: CRCs not checked: no run.lcmlog beside it gives the "
                "run's session"
                + (
                    f"; {self.refused} frames not in the DBC, or with a bad length"
                    if self.refused
                    else ""
                )
            )
        if self.refused == 0:
            return None
        return (
            f"warning: {self.path}: {self.refused} frames not in the DBC, or with a bad length "
            "or CRC"
        )


def info(path) -> tuple[dict, CanEvents]:
    """`log info` of a CAN log, in the shape of an LCM log's."""
    events = CanEvents(path)
    channels: dict[str, dict] = {}
    for t, channel, name, _ in events:
        c = channels.get(channel)
        if c is None:
            c = channels[channel] = {
                "channel": channel,
                "type": f"can:{name}",
                "count": 0,
                "first_utime": t,
                "last_utime": t,
            }
        c["count"] += 1
        c["last_utime"] = t
    for c in channels.values():
        span = (c["last_utime"] - c["first_utime"]) / 1e6
        c["rate_hz"] = (c["count"] - 1) / span if span > 0 else 0.0
    first = min(c["first_utime"] for c in channels.values()) if channels else 0
    last = max(c["last_utime"] for c in channels.values()) if channels else 0
    return {
        "path": str(path),
        "frames": events.frames,
        "refused": events.refused,
        "bytes": events.size,
        "duration_s": (last - first) / 1e6,
        "channels": list(channels.values()),
    }, events


def format_info(result: dict) -> str:
    lines = [
        f"{result['path']}: {result['frames']} CAN frames, {result['refused']} refused, "
        f"duration {result['duration_s']:.3f} s"
    ]
    lines.append(f"  {'channel':<24} {'message':<18} {'count':>9} {'rate Hz':>9}")
    for c in result["channels"]:
        lines.append(f"  {c['channel']:<24} {c['type']:<18} {c['count']:>9} {c['rate_hz']:>9.1f}")
    return "\n".join(lines)
