"""The replay's process (logs/replay.py): the host build of the run's firmware, started on a
log's recorded inputs (`omnitrack-plant --replay`), and the files it leaves. Nothing here loads
numpy or the scoring's modules: `log metrics` starts the replay before they load, and reads
the run beside it."""

import os
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from omnitrack.errors import InputError
from omnitrack.logs.log_head import peek_info
from omnitrack.messages import protocol

MEMORY_DIR = "/dev/shm"  # RAM-backed on Linux
RECORD_FILES = ("telemetry", "actuators")  # plant/replay.hpp's kTelemetryFile, kActuatorsFile


class Replay:
    """One replay of the log at `log_path` by the executable `argv` names (the plant, its --sil
    and the firmware's options), started at once. Its replies go to two files of records, one
    per message type (RECORD_FILES), in memory where there is room for them (MEMORY_DIR): each
    is read as one array, with no log to walk (replay.result)."""

    @classmethod
    def for_log(cls, log_path, argv_of: Callable) -> "Replay | None":
        """The replay of the log's run by the command `argv_of` gives for its first bench_info_t
        (log_head.peek_info), started before the log is read; None where the log does not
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
        self.records = Path(self._dir.name) / "records"
        self.records.mkdir()
        self._err = tempfile.TemporaryFile(dir=self._dir.name)
        env = dict(os.environ)
        env[protocol.ENV_SESSION] = f"{self.session:016x}"  # as the bench gives it the firmware
        self._proc = subprocess.Popen(
            [*self.argv, "--replay", self.log_path, "--prefix", prefix, "--records",
             str(self.records)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=self._err,
            env=env,
        )  # fmt: skip

    def of(self, run) -> bool:
        """Whether this replays the run read_run read (its prefix and session)."""
        return (
            run.info is not None
            and run.prefix == self.prefix
            and run.info.session & 0xFFFF_FFFF_FFFF_FFFF == self.session
        )

    def stop(self) -> None:
        """Ends the replay unread, its files removed."""
        if self._proc.poll() is None:
            self._proc.kill()
        self.close()

    def close(self) -> None:
        """Waits for the process, and removes its files."""
        self._proc.wait()
        self._err.close()
        self._dir.cleanup()

    def finish(self) -> tuple[str, int]:
        """Waits for the replay: (the prefix, the session) it says it replayed, its records
        then in the folder `records` until close(); InputError, with its reason, if it
        failed."""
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
        return done[0][1], int(done[0][2], 16)
