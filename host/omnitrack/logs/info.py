"""`omnitrack log info`: channels, types, counts, rates, duration, sequence gaps and reordering."""

import dataclasses
import struct

import numpy as np

from omnitrack.logs.lcmlog import LcmLog
from omnitrack.logs.malformed import Malformed
from omnitrack.logs.reader import LogEvents
from omnitrack.messages.registry import MessageType, known_types

_UTIME = struct.Struct(">q")  # utime follows the 8-byte fingerprint
_SEQ = struct.Struct(">i")
MAX_LISTED_GAPS = 10


@dataclasses.dataclass
class ChannelStats:
    channel: str
    type_name: str  # "unknown" when no type of hil/msg has the fingerprint
    mtype: MessageType | None = None  # the type of the channel's first message
    count: int = 0
    malformed: int = 0  # messages whose body is not one of mtype: left out of the statistics
    first_utime: int = 0
    last_utime: int = 0
    has_seq: bool = False
    seq_offset: int = 16  # where seq sits (omnitrack.messages.registry)
    first_seq: int | None = None
    last_seq: int | None = None  # the highest seq seen
    missing: int = 0  # sequence numbers skipped
    gaps: list = dataclasses.field(default_factory=list)  # first few (after, before) pairs
    out_of_order: int = 0  # messages whose seq is below the highest seen
    duplicates: int = 0  # messages repeating the highest seq seen
    first_msg_utime: int | None = None  # the messages' own utime (simulated time on the bench)
    last_msg_utime: int | None = None

    @property
    def rate_hz(self):
        """Messages per second of the logger's clock."""
        span = (self.last_utime - self.first_utime) / 1e6
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0

    @property
    def msg_rate_hz(self):
        """Distinct steps per second of the messages' own time (simulated time on the bench)."""
        if self.first_msg_utime is None or self.last_msg_utime is None:
            return None
        span = (self.last_msg_utime - self.first_msg_utime) / 1e6
        steps = self.count - self.duplicates
        return (steps - 1) / span if steps > 1 and span > 0 else 0.0

    def add(self, utime, data):
        if self.count == 0:
            self.first_utime = utime
        self.count += 1
        self.last_utime = utime
        m = self.mtype
        if m is not None:
            # inline for the types of a fixed size, nearly every message of a log
            if (
                (len(data) != m.size or not data.startswith(m.fingerprint))
                if m.size is not None
                else not m.well_formed(data)
            ):
                self.malformed += 1
                return
        if not self.has_seq or len(data) < self.seq_offset + 4:
            return
        utime = _UTIME.unpack_from(data, 8)[0]
        seq = _SEQ.unpack_from(data, self.seq_offset)[0]
        if seq < 0:
            return  # a clock tick or its answer: no step of the run's sequence
        if self.first_msg_utime is None:
            self.first_msg_utime = utime
        self.last_msg_utime = max(self.last_msg_utime or utime, utime)
        if self.last_seq is None:
            self.first_seq = self.last_seq = seq
        elif seq == self.last_seq:
            self.duplicates += 1
        elif seq < self.last_seq:
            self.out_of_order += 1
        else:
            if seq > self.last_seq + 1:
                self.missing += seq - self.last_seq - 1
                if len(self.gaps) < MAX_LISTED_GAPS:
                    self.gaps.append((self.last_seq, seq))
            self.last_seq = seq


def log_info(path, progress=False):
    """(stats by channel in order of appearance, LcmLog): every channel's statistics computed
    over its arrays at once. `progress` is accepted for the CLI; the pass is too short to
    draw one."""
    types = known_types()
    log = LcmLog(path)
    channels: dict[str, ChannelStats] = {}
    # small numbers sort by radix: a log with few channels is grouped in one pass
    ids = log.channel_id.astype(np.uint16) if len(log.channels) <= 1 << 16 else log.channel_id
    order = np.argsort(ids, kind="stable")
    bounds = np.searchsorted(log.channel_id[order], np.arange(len(log.channels) + 1))
    for cid, name in enumerate(log.channels):
        which = order[bounds[cid] : bounds[cid + 1]]
        mtype = types.get(log.data(int(which[0]))[:8])
        stats = channels[name] = ChannelStats(
            name,
            mtype.name if mtype else "unknown",
            mtype,
            has_seq=bool(mtype and mtype.has_seq),
            seq_offset=(mtype.seq_offset or 16) if mtype else 16,
        )
        stats.count = len(which)
        stats.first_utime, stats.last_utime = log.timestamps(which[[0, -1]]).tolist()
        if mtype is not None:
            well = log.well_formed(which, mtype)
            stats.malformed = int(len(which) - np.count_nonzero(well))
            which = which[well]
        if stats.has_seq and len(which):
            _sequence(stats, log, which)
    return channels, log


def _sequence(stats: ChannelStats, log: LcmLog, which: np.ndarray) -> None:
    """The sequence statistics of a channel's well-formed messages, in file order: the same
    counts as a pass that keeps the highest seq seen (ChannelStats.add)."""
    seq = log.field(which, stats.seq_offset, ">i4").astype(np.int64)
    utime = log.field(which, 8, ">i8")
    steps = seq >= 0  # a negative seq is a clock tick or its answer: no step of the run
    seq, utime = seq[steps], utime[steps]
    if not len(seq):
        return
    stats.first_msg_utime, stats.last_msg_utime = int(utime[0]), int(utime.max())
    stats.first_seq = int(seq[0])
    highest = np.maximum.accumulate(seq)
    stats.last_seq = int(highest[-1])
    before = highest[:-1]  # the highest seq before each later message
    later = seq[1:]
    stats.duplicates = int(np.count_nonzero(later == before))
    stats.out_of_order = int(np.count_nonzero(later < before))
    jumps = np.flatnonzero(later > before + 1)
    stats.missing = int((later[jumps] - before[jumps] - 1).sum())
    stats.gaps = [(int(before[j]), int(later[j])) for j in jumps[:MAX_LISTED_GAPS].tolist()]


def log_info_streamed(path):
    """log_info by one pass over lcm's own reader, message by message: the reference that the
    tests hold log_info to."""
    types = known_types()
    events = LogEvents(path)
    channels: dict[str, ChannelStats] = {}
    for event in events:
        stats = channels.get(event.channel)
        if stats is None:
            mtype = types.get(event.data[:8])
            stats = channels[event.channel] = ChannelStats(
                event.channel,
                mtype.name if mtype else "unknown",
                mtype,
                has_seq=bool(mtype and mtype.has_seq),
                seq_offset=(mtype.seq_offset or 16) if mtype else 16,
            )
        stats.add(event.timestamp, event.data)
    return channels, events


def as_dict(channels, events):
    first = min(c.first_utime for c in channels.values())
    last = max(c.last_utime for c in channels.values())
    return {
        "path": events.path,
        "events": events.events,
        "bytes": events.size,
        "duration_s": (last - first) / 1e6,
        "msg_span_s": _msg_span(channels),
        "truncated_at": events.truncated_at,
        "channels": [
            {
                "channel": c.channel,
                "type": c.type_name,
                "count": c.count,
                "malformed": c.malformed,
                "rate_hz": c.rate_hz,
                "first_utime": c.first_utime,
                "last_utime": c.last_utime,
                "msg_rate_hz": c.msg_rate_hz,
                "first_msg_utime": c.first_msg_utime,
                "last_msg_utime": c.last_msg_utime,
                "first_seq": c.first_seq,
                "last_seq": c.last_seq,
                "missing_seq": c.missing if c.has_seq else None,
                "gaps": c.gaps,
                "out_of_order": c.out_of_order if c.has_seq else None,
                "duplicates": c.duplicates if c.has_seq else None,
            }
            for c in channels.values()
        ],
    }


def malformed_warning(info) -> str | None:
    """The one warning for the messages left out of the statistics, or None."""
    malformed = Malformed(info["path"])
    for c in info["channels"]:
        if c["malformed"]:
            malformed.add(c["channel"], c["malformed"])
    return malformed.warning("counted, but left out of the sequence statistics")


def _msg_span(channels):
    spans = [
        (c.first_msg_utime, c.last_msg_utime)
        for c in channels.values()
        if c.first_msg_utime is not None
    ]
    if not spans:
        return None
    return (max(b for _, b in spans) - min(a for a, _ in spans)) / 1e6


def format_text(info) -> str:
    lines = [
        f"{info['path']}: {info['events']} events, {info['bytes']} bytes, "
        f"duration {info['duration_s']:.3f} s of log time"
        + ("" if info["msg_span_s"] is None else f", {info['msg_span_s']:.3f} s of message time")
    ]
    header = (
        f"  {'channel':<24} {'type':<16} {'count':>9} {'rate Hz':>9} {'msg Hz':>8} "
        f"{'first s':>9} {'last s':>9}  sequence"
    )
    lines.append(header)
    t0 = min(c["first_utime"] for c in info["channels"])
    for c in info["channels"]:
        if c["missing_seq"] is None:
            seq = "-"
        elif c["missing_seq"] == 0 and c["out_of_order"] == 0:
            seq = "contiguous"
        else:
            seq = f"{c['missing_seq']} missing, {c['out_of_order']} out of order"
        if c["duplicates"]:
            seq += f", {c['duplicates']} repeated"
        if c["malformed"]:
            seq += f", {c['malformed']} malformed"
        if c["missing_seq"] and c["gaps"]:
            seq += "; gaps " + ", ".join(f"{a}->{b}" for a, b in c["gaps"])
        msg_hz = "-" if c["msg_rate_hz"] is None else f"{c['msg_rate_hz']:.1f}"
        lines.append(
            f"  {c['channel']:<24} {c['type']:<16} {c['count']:>9} "
            f"{c['rate_hz']:>9.1f} {msg_hz:>8} "
            f"{(c['first_utime'] - t0) / 1e6:>9.3f} {(c['last_utime'] - t0) / 1e6:>9.3f}  {seq}"
        )
    return "\n".join(lines)
