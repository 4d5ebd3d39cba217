"""Helpers of the hostile-input tests of the log tools: the command run in this process (fast,
and an escaped exception fails the test as a traceback would), CAN logs written by python-can's
own writers, BLF files built object by object."""

import contextlib
import io
import os
import struct

import can

from omnitrack import cli
from omnitrack.messages import can_frames

NODE = 1
# the messages of both directions that a run's CAN log holds most of
NAMES = ("SENSORS", "BRIDGES", "TEL_STEP")


def omnitrack_here(*args) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of `omnitrack ARGS`, run in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main([str(a) for a in args])
    return status, out.getvalue(), err.getvalue()


def frames(steps=20, t0=1_700_000_000.0) -> list[can.Message]:
    """SENSORS, BRIDGES and TEL_STEP of `steps` steps, 1 ms apart, sealed under session 0."""
    enc = can_frames.Encoder(node=NODE)
    db = can_frames.database()
    out = []
    for k in range(steps):
        for name in NAMES:
            m = db.get_message_by_name(name)
            signals = {s.name: 0 for s in m.signals if s.name not in ("counter", "crc")}
            fid, data = enc.frame(name, **signals)
            out.append(
                can.Message(
                    timestamp=t0 + k * 1e-3,
                    arbitration_id=fid,
                    data=data,
                    is_extended_id=False,
                    channel=0,
                )
            )
    return out


def write_can_log(path, messages=None, **options):
    """A CAN log in the format its suffix names, by python-can's writer for it."""
    with can.Logger(str(path), **options) as writer:
        for m in frames() if messages is None else messages:
            writer.on_message_received(m)
    return path


def no_temporaries(directory) -> bool:
    """No file left behind by atomic_outputs (their names begin with a dot)."""
    return not any(name.startswith(".") for name in os.listdir(directory))


# BLF, as python-can reads it (can/io/blf.py): a 144-byte file header, then objects
BLF_HEADER = b"LOGG" + struct.pack("<L", 144) + bytes(136)


def blf_object(kind: int, body: bytes, size: int | None = None, version: int = 1) -> bytes:
    """An object: LOBJ, its header's size and version, its size, its type, then `body`."""
    head_size = 32 if version == 1 else 40
    size = 16 + len(body) if size is None else size
    return struct.pack("<4sHHLL", b"LOBJ", head_size, version, size, kind) + body


def blf_can_message(fid: int, data: bytes, t_ns: int, size: int | None = None) -> bytes:
    """A CAN_MESSAGE (type 1) at t_ns after the file's start, timed in nanoseconds."""
    v1 = struct.pack("<LHHQ", 2, 0, 0, t_ns)
    payload = struct.pack("<HBBL8s", 1, 0, len(data), fid, data.ljust(8, b"\0"))
    return blf_object(1, v1 + payload, size)


def blf_container(inner: bytes, method: int = 0, packed: bytes | None = None) -> bytes:
    """A LOG_CONTAINER (type 10) holding `inner`, stored (method 0) or as `packed` bytes."""
    body = struct.pack("<H6xL4x", method, len(inner)) + (inner if packed is None else packed)
    obj = blf_object(10, body)
    return obj + bytes(len(obj) % 4)


def blf_file(*containers: bytes) -> bytes:
    return BLF_HEADER + b"".join(containers)


def blf_frames(n=5) -> bytes:
    """The inner objects of n frames of the DBC, 1 ms apart."""
    return b"".join(
        blf_can_message(m.arbitration_id, bytes(m.data), k * 1_000_000)
        for k, m in enumerate(frames(n)[:n])
    )
