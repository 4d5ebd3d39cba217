"""The score's own control: the host build of the firmware's portable core (the SIL's, linked
into the plant) replayed on a run's recorded inputs, the bench's RUN and PATH and the plant's
SENSORS and clock ticks of the run's session, in the log's order (`omnitrack-plant --replay`).

It gives X_d, u, U_H, the path clock and the status of every step, bit for bit, on any link: a
CAN run's telemetry carries X_d and u only on some steps, in fewer bits, and no link's telemetry
is what a score may trust. The replayed commands are also the back-to-back check of the target:
each step's bridges (PWM compare and direction, which every link carries) must be the ones the
target sent.

The replay runs beside the reading of the log (start, then result), in a process of its own.
"""

import dataclasses
import os
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from omnitrack.errors import InputError
from omnitrack.logs.lcmlog import LcmLog
from omnitrack.logs.run_record import first_of_each_step, peek_info, rows_of
from omnitrack.messages import lcmtypes, protocol

BRIDGE_FIELDS = ("pwm_compare", "direction")  # what every link carries of a command
MEMORY_DIR = "/dev/shm"  # RAM-backed on Linux


@dataclasses.dataclass
class Replayed:
    telemetry: np.ndarray  # telemetry_t records, the first of each step, in seq order
    actuators: np.ndarray  # actuators_t records of the steps (seq >= 0), likewise
    unsolicited: np.ndarray  # the supervisor's actuators_t between samples, in order
    prefix: str
    session: int


class Replay:
    """One replay of the log at `log_path` by the executable `argv` names (the plant, its --sil
    and the firmware's options), started at once. Its replies go to a file in memory where
    there is room for them (MEMORY_DIR), which is mapped, not read through a pipe."""

    @classmethod
    def for_log(cls, log_path, argv_of: Callable) -> "Replay | None":
        """The replay of the log's run by the command `argv_of` gives for its first bench_info_t
        (run_record.peek_info), started before the log is read; None where the log does not
        open with one."""
        peeked = peek_info(log_path)
        if peeked is None:
            return None
        info, prefix = peeked
        if prefix is None:
            return None
        replay = cls(argv_of(info), log_path, prefix, info.session)
        replay.peeked = info.encode()
        return replay

    def __init__(self, argv: Sequence, log_path, prefix: str, session: int):
        """The replay of the run of channel prefix `prefix` and session `session`."""
        self.argv = [str(a) for a in argv]
        self.peeked: bytes | None = None  # the bench_info_t it was started for (for_log)
        self.log_path, self.prefix = str(log_path), prefix
        self.session = session & 0xFFFF_FFFF_FFFF_FFFF
        exe = Path(self.argv[0])
        if not exe.is_file():
            raise InputError(f"{exe}: no replay build (make builds it)")
        memory = MEMORY_DIR if os.access(MEMORY_DIR, os.W_OK | os.X_OK) else None
        self._dir = tempfile.TemporaryDirectory(prefix="omnitrack-replay-", dir=memory)
        self._out = Path(self._dir.name) / "replay.lcmlog"
        self._err = tempfile.TemporaryFile(dir=self._dir.name)
        env = dict(os.environ)
        env[protocol.ENV_SESSION] = f"{self.session:016x}"  # as the bench gives it the firmware
        self._proc = subprocess.Popen(
            [*self.argv, "--replay", self.log_path, "--prefix", prefix, "--log", str(self._out)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=self._err,
            env=env,
        )

    def of(self, run) -> bool:
        """Whether this replays the run read_run read (its prefix and session)."""
        return (
            run.info is not None
            and run.prefix == self.prefix
            and run.info.session & 0xFFFF_FFFF_FFFF_FFFF == self.session
        )

    def result(self) -> Replayed:
        try:
            return self._result()
        finally:
            self._err.close()
            self._dir.cleanup()

    def _result(self) -> Replayed:
        self._proc.wait()
        self._err.seek(0)
        lines = self._err.read(1 << 16).decode("utf-8", "replace").splitlines()
        if self._proc.returncode != 0:
            why = next((x for x in reversed(lines) if x.startswith("error:")), None)
            raise InputError(
                f"{self.log_path}: the replay failed: "
                + (why[len("error: ") :] if why else f"exit status {self._proc.returncode}")
            )
        done = [x.split() for x in lines if x.startswith("replayed ")]
        if len(done) != 1 or len(done[0]) != 3:
            raise InputError(f"{self.log_path}: the replay did not say which run it replayed")
        prefix, session = done[0][1], int(done[0][2], 16)
        t = lcmtypes.load()
        if self._out.stat().st_size == 0:
            empty_t = np.zeros(0, dtype=lcmtypes.record_dtype(t.telemetry_t))
            empty_a = np.zeros(0, dtype=lcmtypes.record_dtype(t.actuators_t))
            return Replayed(empty_t, empty_a, empty_a, prefix, session)
        log = LcmLog(self._out)
        tel, _ = log.fixed(log.on_channel(prefix + "TELEMETRY"), t.telemetry_t)
        act, _ = log.fixed(log.on_channel(prefix + "ACTUATORS"), t.actuators_t)
        unsolicited = act[act["seq"] == protocol.ACTUATORS_UNSOLICITED_SEQ]
        # fixed() gathers copies: nothing refers to the map, which goes with the folder
        return Replayed(
            first_of_each_step(tel), first_of_each_step(act), unsolicited, prefix, session
        )


def back_to_back(target: np.ndarray, host: np.ndarray) -> dict:
    """The target's commands of each step (actuators_t records, first of each step, in seq
    order) against the host build's: how many steps both answered, how many only one did, and
    the first step whose bridges differ, with both commands."""
    seqs, ti, hi = np.intersect1d(
        target["seq"].astype(np.int64),
        host["seq"].astype(np.int64),
        assume_unique=True,
        return_indices=True,
    )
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
    seqs, pi, ti = np.intersect1d(
        run.states["seq"].astype(np.int64),
        replayed.telemetry["seq"].astype(np.int64),
        assume_unique=True,
        return_indices=True,
    )
    return dataclasses.replace(
        run,
        telemetry=rows_of(replayed.telemetry, ti),
        plant=rows_of(run.states, pi),
        unsolicited=replayed.unsolicited,
        recorded=run,
    )
