"""The score's own control: the host build of the firmware's portable core (the SIL's, linked
into the plant) replayed on a run's recorded inputs, the bench's RUN and PATH and the plant's
SENSORS and clock ticks of the run's session, in the log's order (`omnitrack-plant --replay`).

It gives X_d, u, U_H, the path clock and the status of every step, bit for bit, on any link: a
CAN run's telemetry carries X_d and u only on some steps, in fewer bits, and no link's telemetry
is what a score may trust. The replayed commands are also the back-to-back check of the target:
each step's bridges (PWM compare and direction, which every link carries) must be the ones the
target sent.

The replay runs beside the reading of the log, in a process of its own (logs/replay_process.py:
start it, then take its result here).
"""

import dataclasses
import mmap

import numpy as np

from omnitrack.errors import InputError
from omnitrack.logs.replay_process import RECORD_FILES, Replay
from omnitrack.logs.run_record import first_of_each_step, rows_of
from omnitrack.messages import lcmtypes, protocol

BRIDGE_FIELDS = ("pwm_compare", "direction")  # what every link carries of a command
__all__ = ["Replay", "Replayed", "back_to_back", "result", "scored_run"]


@dataclasses.dataclass
class Replayed:
    telemetry: np.ndarray  # telemetry_t records, the first of each step, in seq order
    actuators: np.ndarray  # actuators_t records of the steps (seq >= 0), likewise
    unsolicited: np.ndarray  # the supervisor's actuators_t between samples, in order
    prefix: str
    session: int


def result(replay: Replay) -> Replayed:
    """The replayed run's records, once its process is done (its files then removed)."""
    try:
        prefix, session = replay.finish()
        t = lcmtypes.load()
        tel = _records(replay, RECORD_FILES[0], t.telemetry_t)
        act = _records(replay, RECORD_FILES[1], t.actuators_t)
    finally:
        replay.close()
    unsolicited = act[act["seq"] == protocol.ACTUATORS_UNSOLICITED_SEQ]
    return Replayed(first_of_each_step(tel), first_of_each_step(act), unsolicited, prefix, session)


def _records(replay: Replay, name: str, cls) -> np.ndarray:
    """The messages of the fixed-size type `cls` in the replay's file `name`, one array; the
    file must hold whole messages of that type, its fingerprint on each."""
    dtype = lcmtypes.record_dtype(cls)
    path = replay.records / name
    size = path.stat().st_size if path.is_file() else -1
    if size < 0 or size % dtype.itemsize:
        raise InputError(f"{replay.log_path}: the replay's {name} holds no whole messages")
    records = _mapped(path, dtype) if size else np.zeros(0, dtype=dtype)
    fingerprint = np.uint64(int.from_bytes(cls._get_packed_fingerprint(), "big"))
    if not bool(np.all(records["fingerprint"] == fingerprint)):
        raise InputError(f"{replay.log_path}: the replay's {name} holds other messages")
    return records


def _mapped(path, dtype) -> np.ndarray:
    """The file's records, mapped read-only: the pages the replay wrote are the array's (the
    mapping outlives the file's removal)."""
    with open(path, "rb") as f:
        flags = mmap.MAP_PRIVATE | getattr(mmap, "MAP_POPULATE", 0)
        buf = mmap.mmap(f.fileno(), 0, flags=flags, prot=mmap.PROT_READ)
    return np.frombuffer(buf, dtype=dtype)


def _common_steps(a: np.ndarray, b: np.ndarray):
    """(the seqs both have, their rows in a, their rows in b), of two arrays of distinct seqs in
    order: at once where they are the same steps (a whole run both answered)."""
    a, b = a.astype(np.int64), b.astype(np.int64)
    if len(a) == len(b) and np.array_equal(a, b):
        rows = np.arange(len(a))
        return a, rows, rows
    return np.intersect1d(a, b, assume_unique=True, return_indices=True)


def back_to_back(target: np.ndarray, host: np.ndarray) -> dict:
    """The target's commands of each step (actuators_t records, first of each step, in seq
    order) against the host build's: how many steps both answered, how many only one did, and
    the first step whose bridges differ, with both commands."""
    seqs, ti, hi = _common_steps(target["seq"], host["seq"])
    differs = np.zeros(len(seqs), dtype=bool)
    for f in BRIDGE_FIELDS:
        differs |= (target[f][ti].astype(np.int64) != host[f][hi].astype(np.int64)).any(axis=1)
    where = np.flatnonzero(differs)
    first = None
    if len(where):
        k = int(where[0])
        sent = " ".join(f"{f} {target[f][ti[k]].astype(int).tolist()}" for f in BRIDGE_FIELDS)
        host_gives = " ".join(f"{f} {host[f][hi[k]].astype(int).tolist()}" for f in BRIDGE_FIELDS)
        first = f"step {int(seqs[k])}: the target sent {sent}, the host build {host_gives}"
    return {
        "steps": int(len(seqs)),  # both answered
        "differ": int(len(where)),
        "target_only": int(len(target) - len(seqs)),
        "host_only": int(len(host) - len(seqs)),
        "first_difference": first,
    }


def scored_run(run, replayed: Replayed):
    """The run as the score sees it: each step that the log has the plant's state of, with the
    replay's telemetry and the replay's unsolicited commands; the log's own record stays as
    `recorded`, for the link's facts."""
    if run.info is None or replayed.session != run.info.session & 0xFFFF_FFFF_FFFF_FFFF:
        raise InputError(
            f"the replay took the run of session {replayed.session:016x}, the log's bench "
            f"names another"
        )
    seqs, pi, ti = _common_steps(run.states["seq"], replayed.telemetry["seq"])
    return dataclasses.replace(
        run,
        telemetry=rows_of(replayed.telemetry, ti),
        plant=rows_of(run.states, pi),
        unsolicited=replayed.unsolicited,
        recorded=run,
    )
