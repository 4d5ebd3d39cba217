"""The child processes of a run (plant, firmware) and the cores they run on."""

import ctypes
import fcntl
import os
import signal
import subprocess
import tempfile
import threading
from pathlib import Path

from omnitrack import input_files
from omnitrack.errors import RunError


def usage(pid: int) -> dict | None:
    """A process's CPU time and its sleeps so far, all its threads' (Linux /proc): None where it
    cannot be read. A sleep is a voluntary context switch: each one costs a wake-up to end."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        ticks = os.sysconf("SC_CLK_TCK")
        # the fields after the command's closing parenthesis: utime and stime are the 12th and 13th
        fields = stat[stat.rindex(")") + 2 :].split()
        sleeps = 0
        for status in Path(f"/proc/{pid}/task").glob("*/status"):
            for line in status.read_text().splitlines():
                if line.startswith("voluntary_ctxt_switches:"):
                    sleeps += int(line.split()[1])
        return {
            "user_s": int(fields[11]) / ticks,
            "system_s": int(fields[12]) / ticks,
            "sleeps": sleeps,
        }
    except (OSError, ValueError, IndexError):
        return None


class CpuPool:
    """Hands each lock-step run a core of its own. A run's plant and firmware share that core:
    lock-step hands control back and forth every step, and waking a process on the same core
    is several times cheaper than across cores. A core is claimed machine-wide, by a lock file
    held while a run uses it, so that runs of other processes (parallel tests, campaign runs)
    get distinct cores too. When every core is claimed, a run shares this process's least used
    core, or goes unpinned if `share_when_full` is false."""

    def __init__(self, cpus=None, share_when_full=True):
        self.cpus = sorted(os.sched_getaffinity(0) if cpus is None else cpus)
        self.share_when_full = share_when_full
        self._users = dict.fromkeys(self.cpus, 0)
        self._held: dict = {}  # cpu -> the open lock file that claims it
        self._lock = threading.Lock()

    def _claim(self, cpu: int) -> bool:
        lock = open(Path(tempfile.gettempdir()) / f"omnitrack-lockstep-cpu{cpu}.lock", "wb")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            return False
        self._held[cpu] = lock
        return True

    def acquire(self) -> int | None:
        """A core for one run, or None on a single-core machine (no pinning)."""
        if len(self.cpus) <= 1:
            return None
        with self._lock:
            # the highest-numbered first: a single run gets the last core, as the rest of
            # the machine tends to start on the first ones
            order = sorted(reversed(self.cpus), key=lambda c: self._users[c])
            cpu = next((c for c in order if self._users[c] == 0 and self._claim(c)), None)
            if cpu is None and self.share_when_full:
                cpu = order[0]
            if cpu is not None:
                self._users[cpu] += 1
            return cpu

    def release(self, cpu: int | None) -> None:
        if cpu is not None:
            with self._lock:
                self._users[cpu] -= 1
                if self._users[cpu] == 0 and cpu in self._held:
                    self._held.pop(cpu).close()


LOCKSTEP_CPUS = CpuPool()


def pin(pid: int, cpu: int) -> None:
    """Pins a process to `cpu`, under SCHED_BATCH: without wake-up preemption, a process that
    publishes runs on until it blocks, so the receivers read its messages in one wake-up, not
    one each. Done from the parent once the child runs: a preexec_fn that does more than one
    system call is not safe while other threads (parallel runs) exist."""
    try:
        os.sched_setaffinity(pid, {cpu})
        os.sched_setscheduler(pid, os.SCHED_BATCH, os.sched_param(0))
    except ProcessLookupError:
        pass  # it has exited already; its exit status tells why


_PR_SET_PDEATHSIG = 1
# Looked up here, once: a forked child about to exec must not load a library (dlopen locks).
_prctl = ctypes.CDLL(None, use_errno=True).prctl
_prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
_prctl.restype = ctypes.c_int


def die_with_parent(parent: int) -> None:
    """Has the kernel SIGKILL this process when the thread that forked it exits (PDEATHSIG);
    a parent gone before that (this process was adopted) ends it at once."""
    if _prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code))
    if os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGKILL)


_PR_SET_NAME = 15


def set_name(name: str) -> None:
    """The calling thread's name, as /proc/PID/comm and ps show it (at most 15 bytes)."""
    buffer = ctypes.create_string_buffer(name.encode()[:15])
    _prctl(_PR_SET_NAME, ctypes.addressof(buffer), 0, 0, 0)


def dies_with_caller():
    """A preexec_fn: the process it starts dies when the calling thread does, so that thread
    must outlive it (it waits for it). A system call and a getppid, nothing that takes a lock
    another thread could hold at the fork."""
    parent = os.getpid()
    return lambda: die_with_parent(parent)


def describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


class Child:
    """A named child process whose stderr goes to a file in the run directory. It dies with the
    thread that starts it (dies_with_caller): no plant or firmware outlives its run's process."""

    def __init__(
        self,
        name: str,
        argv: list,
        err_path: Path,
        stdout=subprocess.DEVNULL,
        cpu: int | None = None,
        env: dict | None = None,
    ):
        self.name = name
        self.argv = [str(a) for a in argv]
        self.err_path = err_path
        self._err = open(err_path, "wb")
        try:
            self.proc = subprocess.Popen(
                self.argv,
                stdin=subprocess.DEVNULL,
                stdout=stdout,
                stderr=self._err,
                env=env,
                preexec_fn=dies_with_caller(),
            )
        except OSError as exc:
            self._err.close()
            raise RunError(f"the {name} could not be started: {exc.strerror}") from None
        if cpu is not None:
            pin(self.proc.pid, cpu)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def poll(self):
        return self.proc.poll()

    def last_error_line(self) -> str:
        self._err.flush()
        lines = input_files.tail_lines(self.err_path)
        return lines[-1].strip().removeprefix("error: ") if lines else ""

    def stop(self, sig=signal.SIGTERM, grace_s: float = 2.0) -> int:
        """Sends `sig` to this one process, then SIGKILL if it outlives `grace_s`."""
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(sig)
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._err.close()
        return self.proc.returncode
