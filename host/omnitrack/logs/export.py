"""`omnitrack log export`: one CSV or Parquet table per channel, one column per field.

Columns: log_time_s (the logger's receive time, from the first event), time_s (the message's
own utime in seconds, where it has one), then every field, arrays flattened as name_i[_j].
"""

import contextlib
import csv
import os
import re
import zlib

from omnitrack.atomic_files import atomic_outputs, make_dir
from omnitrack.errors import InputError
from omnitrack.logs.malformed import Malformed
from omnitrack.logs.reader import LogEvents
from omnitrack.messages.registry import MalformedMessage, known_types

PARQUET_BATCH = 8192


MAX_STEM = 200  # characters of a table's name before its format: below NAME_MAX with room


def _file_name(channel, fmt, taken: set) -> str:
    """A file name for the channel's table, unique among `taken`: channels that differ only in
    the characters a file name leaves out ("A/B", "A_B") must not overwrite each other."""
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", channel)
    if len(stem) > MAX_STEM or stem in taken:
        stem = f"{stem[:MAX_STEM]}-{zlib.crc32(channel.encode()):08x}"
    while stem in taken:
        stem += "_"
    taken.add(stem)
    return stem + "." + fmt


class _CsvTable:
    def __init__(self, path, columns):
        self.file = open(path, "w", newline="")
        self.writer = csv.writer(self.file)
        self.writer.writerow(columns)

    def append(self, row):
        self.writer.writerow([repr(v) if isinstance(v, float) else v for v in row])

    def close(self):
        self.file.close()


class _ParquetTable:
    def __init__(self, path, columns):
        import pyarrow.parquet

        self.pq = pyarrow.parquet
        self.path, self.columns, self.rows, self.writer = path, columns, [], None

    def append(self, row):
        self.rows.append(row)
        if len(self.rows) >= PARQUET_BATCH:
            self._flush()

    def _flush(self):
        import pyarrow

        if not self.rows:
            return
        table = pyarrow.table({c: [r[i] for r in self.rows] for i, c in enumerate(self.columns)})
        if self.writer is None:
            self.writer = self.pq.ParquetWriter(self.path, table.schema)
        self.writer.write_table(table)
        self.rows = []

    def close(self):
        self._flush()
        if self.writer is not None:
            self.writer.close()


def export_can(path, fmt, out_dir):
    """The tables of a CAN log: one per node and message, log_time_s then the raw signals.
    Returns ({channel: (file, rows)}, the CanEvents read, whose warnings() the caller tells)."""
    from omnitrack.logs.can_log import CanEvents

    events = CanEvents(path)  # the log opened and checked before anything is written
    tables: dict[str, list] = {}
    taken: set[str] = set()
    first = None
    with contextlib.ExitStack() as stack:
        for t, channel, _, signals in events:
            first = t if first is None else first
            table = tables.get(channel)
            if table is None:
                # made with the first frame read: a log that yields none leaves nothing behind
                make_dir(out_dir)
                target = os.path.join(out_dir, _file_name(channel, fmt, taken))
                (tmp,) = stack.enter_context(atomic_outputs([target]))
                writer = (_CsvTable if fmt == "csv" else _ParquetTable)(
                    tmp, ["log_time_s", *signals]
                )
                stack.callback(writer.close)
                table = tables[channel] = [writer, target, 0]
            table[0].append([(t - first) / 1e6, *signals.values()])
            table[2] += 1
    make_dir(out_dir)  # a sound log without frames: its (empty) output folder
    return {ch: (t[1], t[2]) for ch, t in tables.items()}, events


def export(path, fmt, out_dir, progress=False, warn=print):
    """Writes the tables; returns ({channel: (file, rows)}, LogEvents). A channel takes the type
    of its first message: unknown types are skipped with a warning, and messages whose body is
    not one of the channel's type are counted and skipped, with one warning."""
    if fmt not in ("csv", "parquet"):
        raise InputError(f"unknown export format {fmt!r}: use csv or parquet")
    events = LogEvents(path, progress=progress)  # opened and checked before anything is written
    make_dir(out_dir)
    types = known_types()
    malformed = Malformed(path)
    tables: dict[str, list] = {}  # channel -> [type, writer, file, rows]
    skipped: set[str] = set()
    taken: set[str] = set()
    first = None
    # every table is written to a temporary file and renamed only when the whole log is read
    with contextlib.ExitStack() as stack:
        for event in events:
            first = event.timestamp if first is None else first
            table = tables.get(event.channel)
            if table is None:
                if event.channel in skipped:
                    continue
                mtype = types.get(event.data[:8])
                if mtype is None:
                    skipped.add(event.channel)
                    warn(f"warning: {path}: channel {event.channel} has an unknown type; skipped")
                    continue
                target = os.path.join(out_dir, _file_name(event.channel, fmt, taken))
                (tmp,) = stack.enter_context(atomic_outputs([target]))
                columns = ["log_time_s"] + (["time_s"] if mtype.has_seq else []) + mtype.columns()
                writer = (_CsvTable if fmt == "csv" else _ParquetTable)(tmp, columns)
                stack.callback(writer.close)
                table = tables[event.channel] = [mtype, writer, target, 0]
            mtype, writer = table[0], table[1]
            try:
                msg = mtype.decode(event.data)
            except MalformedMessage:
                malformed.add(event.channel)
                continue
            lead = [(event.timestamp - first) / 1e6] + ([msg.utime / 1e6] if mtype.has_seq else [])
            writer.append(lead + mtype.row(msg))
            table[3] += 1
    if malformed.warning():
        warn(malformed.warning())
    return {ch: (t[2], t[3]) for ch, t in tables.items()}, events
