"""CAN logs: candump (-L), ASC and BLF files read by python-can's readers (through
omnitrack.logs.can_readers, which bounds what they trust) and decoded with the DBC, one channel
per node and message (`can/<node>/<MESSAGE>`), for `omnitrack log info` and `omnitrack log
export`. Frames the DBC does not know, or with a bad length or CRC, are counted. A log damaged
part-way is read up to the damage, which a warning names (exit 3, as for an LCM log).
"""

from collections.abc import Iterator
from pathlib import Path

from omnitrack.errors import DamagedLogError, InputError
from omnitrack.logs.reader import LogEvents
from omnitrack.messages import lcmtypes
from omnitrack.messages.registry import MalformedMessage, decode_exact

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
                return decode_exact(bench, event.data).session
    except (InputError, MalformedMessage):
        return None
    return None


def is_can_log(path) -> bool:
    return Path(path).suffix.lower() in SUFFIXES


class CanEvents:
    """Iterate once: (time_us, channel, message name, raw signals) per decoded frame. After the
    loop, `refused` counts the frames that did not decode, and `damage` says where and why the
    file stopped being readable (None: read to its end)."""

    def __init__(self, path):
        from omnitrack.logs import can_readers  # python-can loads only for a CAN log

        self.path = Path(path)
        self.frames = 0
        self.refused = 0
        self.damage: str | None = None
        try:
            self._reader = can_readers.CanLogReader(self.path)
        except can_readers.CanLogDamage as exc:  # a BLF header past its signature
            raise DamagedLogError(f"{self.path}: not a readable BLF log: {exc}") from None
        self.size = self._reader.size
        # The CRCs fold in the run's session, which the LCM log beside a bench run's CAN log
        # holds; without it the CRCs cannot be checked.
        self.session = session_beside(self.path)

    def __iter__(self) -> Iterator[tuple[int, str, str, dict]]:
        from omnitrack.logs.can_readers import CanLogDamage
        from omnitrack.messages import can_frames  # cantools loads only for a CAN log's frames

        kind = self._reader.kind
        try:
            for frame in self._reader:
                self.frames += 1
                decoded = None
                # a DLC that disagrees with the data it came with is a bad length too
                if not (
                    frame.is_extended_id
                    or frame.is_remote_frame
                    or frame.is_error_frame
                    or frame.dlc != len(frame.data)
                ):
                    decoded = can_frames.decode(
                        frame.arbitration_id, bytes(frame.data), self.session
                    )
                if decoded is None:
                    self.refused += 1
                    continue
                name, node, signals = decoded
                yield int(round(frame.timestamp * 1e6)), f"can/{node}/{name}", name, signals
        except CanLogDamage as exc:
            if self.frames == 0:
                # a BLF is known by its signature: damaged; a text log that opens with no frame
                # may be any text
                error = DamagedLogError if kind == "BLF" else InputError
                raise error(f"{self.path}: not a readable {kind} log: {exc}") from None
            self.damage = f"damaged {kind} log at {exc.where} ({exc.why})"
        if self.frames == 0:
            raise InputError(f"{self.path}: no CAN frame in it")

    def warnings(self) -> list[str]:
        """One line per cause: the damage the reading stopped at, the frames refused."""
        lines = []
        if self.damage is not None:
            lines.append(
                f"warning: {self.path}: {self.damage}; read {self.frames} frames before it"
            )
        refused = ""
        if self.refused:
            checked = "length" if self.session is None else "length or CRC"
            refused = f"{self.refused} frames not in the DBC, or with a bad {checked}"
        if self.session is None:
            lines.append(
                f"warning: {self.path}: CRCs not checked: no run.lcmlog beside it gives the "
                "run's session" + (f"; {refused}" if refused else "")
            )
        elif refused:
            lines.append(f"warning: {self.path}: {refused}")
        return lines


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
        "damage": events.damage,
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
