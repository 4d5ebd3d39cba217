"""The frames of a CAN log file (candump -L `.log`, `.asc`, `.blf`), read by python-can's readers
with every length they would trust bounded first, and every error their parsers raise on
damaged bytes turned into one CanLogDamage that says where: a line of a text log, the byte offset
of a BLF object.

Bounds: a regular file, opened without blocking (a FIFO or /dev/zero is refused at once); lines
of at most MAX_LINE characters; BLF objects, and containers once inflated, of at most MAX_OBJECT
bytes; inner BLF objects long enough to move python-can's parser on (one of 0 bytes is found
again at the same place, for ever); frame times that are finite and in range.
"""

import logging
import math
import os
import struct
import zlib
from collections.abc import Generator, Iterator
from typing import Any, cast

from can.io import blf
from can.io.asc import ASCReader
from can.io.canutils import CanutilsLogReader
from can.message import Message

from omnitrack.errors import InputError
from omnitrack.input_files import check_regular, open_regular

MAX_LINE = 4096  # characters: a CAN FD frame's line in ASC has under 400
MAX_OBJECT = 16 << 20  # bytes: python-can writes containers of 128 KiB, Vector's tools similar
# seconds, since the epoch or the log's start: past any recording, and within MCAP's uint64 ns
MAX_TIME_S = 2.0**33
KINDS = {".log": "candump", ".asc": "ASC", ".blf": "BLF"}

# python-can's readers log what they skip (a DLC that disagrees with the data, an unknown
# compression); the log tools count such frames instead of printing stray lines
logging.getLogger("can.io").addHandler(logging.NullHandler())


class CanLogDamage(Exception):
    def __init__(self, where: str, why: str):
        super().__init__(f"{where}: {why}")
        self.where, self.why = where, why


def _describe(exc: Exception) -> str:
    """One short printable line for whatever a parser raised."""
    text = str(exc) or type(exc).__name__
    text = "".join(c if c.isprintable() else "?" for c in text)
    return text if len(text) <= 120 else text[:117] + "..."


class _Lines:
    """The lines of a text log, at most MAX_LINE characters each, numbered as they are read."""

    def __init__(self, file):
        self.file, self.number = file, 0

    def __iter__(self):
        return self

    def __next__(self) -> str:
        line = self.file.readline(MAX_LINE + 1)
        if not line:
            raise StopIteration
        self.number += 1
        if len(line) > MAX_LINE:
            raise CanLogDamage(f"line {self.number}", f"a line over {MAX_LINE} characters")
        return line

    def close(self) -> None:
        self.file.close()


_OBJ = blf.OBJ_HEADER_BASE_STRUCT
_OBJ_HEADERS = {1: blf.OBJ_HEADER_V1_STRUCT.size, 2: blf.OBJ_HEADER_V2_STRUCT.size}
# the bytes python-can unpacks after an object's header, by object type
_PAYLOADS = {
    blf.CAN_MESSAGE: blf.CAN_MSG_STRUCT.size,
    blf.CAN_MESSAGE2: blf.CAN_MSG_STRUCT.size,
    blf.CAN_ERROR_EXT: blf.CAN_ERROR_EXT_STRUCT.size,
    blf.CAN_FD_MESSAGE: blf.CAN_FD_MSG_STRUCT.size,
    blf.CAN_FD_MESSAGE_64: blf.CAN_FD_MSG_64_STRUCT.size,
}


class _BoundedBLF(blf.BLFReader):
    """python-can's BLF reader, its file-level loop replaced by one that checks each size before
    it reads or inflates, and each container's objects walked before python-can parses them."""

    def __init__(self, file, path, size: int):
        head = file.read(blf.FILE_HEADER_STRUCT.size)
        if head[:4] != b"LOGG":
            raise InputError(f"{path}: not a BLF file (no LOGG signature at byte 0)")
        self.at = 0  # where the object being read begins
        if len(head) < blf.FILE_HEADER_STRUCT.size:
            raise CanLogDamage("byte 0", "the file ends inside the BLF header")
        header_size = struct.unpack_from("<L", head, 4)[0]
        if not blf.FILE_HEADER_STRUCT.size <= header_size <= min(size, MAX_OBJECT):
            raise CanLogDamage("byte 4", f"a header size of {header_size}")
        file.seek(0)
        super().__init__(file)

    def _damage(self, why: str) -> CanLogDamage:
        return CanLogDamage(f"the object at byte {self.at}", why)

    def __iter__(self) -> Generator[Message, None, None]:
        while True:
            self.at = self.file.tell()
            head = self.file.read(_OBJ.size)
            if not head:
                break
            if len(head) < _OBJ.size:
                raise self._damage("the file ends inside its header")
            signature, _, _, size, kind = _OBJ.unpack(head)
            if signature != b"LOBJ":
                raise self._damage("no LOBJ signature")
            if not _OBJ.size <= size <= MAX_OBJECT:
                raise self._damage(f"a size of {size} bytes")
            body = self.file.read(size - _OBJ.size)
            if len(body) < size - _OBJ.size:
                raise self._damage("the file ends inside it")
            self.file.read(size % 4)  # padding, as python-can reads it
            if kind == blf.LOG_CONTAINER:
                yield from self._parse_container(self._inflate(body))
        self.stop()

    def _inflate(self, body: bytes) -> bytes:
        if len(body) < blf.LOG_CONTAINER_STRUCT.size:
            raise self._damage("a container shorter than its header")
        method, _ = blf.LOG_CONTAINER_STRUCT.unpack_from(body)
        packed = body[blf.LOG_CONTAINER_STRUCT.size :]
        if method == blf.NO_COMPRESSION:
            return packed
        if method != blf.ZLIB_DEFLATE:
            raise self._damage(f"a container of compression method {method}")
        try:
            data = zlib.decompressobj().decompress(packed, MAX_OBJECT + 1)
        except zlib.error as exc:
            raise self._damage(f"a container that does not inflate ({exc})") from None
        if len(data) > MAX_OBJECT:
            raise self._damage(f"a container that inflates past {MAX_OBJECT} bytes")
        return data

    def _parse_container(self, data: bytes) -> Iterator[Message]:
        self._check_objects(self._tail + data)  # python-can parses the last one's tail first
        return super()._parse_container(data)

    def _check_objects(self, data: bytes) -> None:
        """Walks the objects as python-can's _parse_data will, stopping where it does when an
        object runs on into the next container."""
        pos = 0
        while True:
            found = data.find(b"LOBJ", pos, pos + 8)  # after up to 7 bytes of padding
            if found < 0:
                if pos + 8 > len(data):
                    return
                raise self._damage("no LOBJ signature where the next inner object begins")
            if found + _OBJ.size > len(data):
                return
            _, _, version, size, kind = _OBJ.unpack_from(data, found)
            head = _OBJ_HEADERS.get(version)
            if head is None:
                raise self._damage(f"an inner object of header version {version}")
            need = _OBJ.size + head + _PAYLOADS.get(kind, 0)
            if not need <= size <= MAX_OBJECT:
                raise self._damage(f"an inner object of {size} bytes (type {kind})")
            if found + size > len(data):
                return
            pos = found + size


class CanLogReader:
    """Iterate once over the frames of a CAN log; raises CanLogDamage where the file is damaged,
    after yielding every frame before it. `kind` is "candump", "ASC" or "BLF"."""

    def __init__(self, path):
        self.path = str(path)
        suffix = os.path.splitext(self.path)[1].lower()
        self.kind = KINDS.get(suffix, "candump")
        if not os.path.lexists(self.path):
            raise InputError(f"{self.path}: no such file")
        self.size = check_regular(self.path, "CAN log", None)  # any size: it is streamed
        if self.size == 0:
            raise InputError(f"{self.path}: empty file, not a CAN log")
        fd = open_regular(self.path, "CAN log")
        self._lines: _Lines | None = None
        self._blf: _BoundedBLF | None = None
        self._reader: Any
        if self.kind == "BLF":
            self._file: Any = os.fdopen(fd, "rb")
            try:
                self._reader = self._blf = _BoundedBLF(self._file, self.path, self.size)
            except BaseException:
                self._file.close()
                raise
        else:
            # a bit flipped in a channel name is no reason to stop: the name is not used
            self._file = open(fd, encoding="utf-8", errors="replace")
            self._lines = _Lines(self._file)
            reader = ASCReader if self.kind == "ASC" else CanutilsLogReader
            self._reader = reader(cast(Any, self._lines))

    def where(self) -> str:
        if self._lines is not None:
            return f"line {self._lines.number}"
        assert self._blf is not None
        return f"the object at byte {self._blf.at}"

    def __iter__(self) -> Iterator[Message]:
        frames = iter(self._reader)
        try:
            while True:
                try:
                    frame = next(frames)
                except StopIteration:
                    return
                except CanLogDamage:
                    raise
                except Exception as exc:  # python-can's parsers raise whatever the bytes lead to
                    raise CanLogDamage(self.where(), _describe(exc)) from None
                t = frame.timestamp
                if not (math.isfinite(t) and 0 <= t < MAX_TIME_S):
                    raise CanLogDamage(self.where(), f"a frame time of {t!r} s")
                yield frame
        finally:
            self._file.close()
