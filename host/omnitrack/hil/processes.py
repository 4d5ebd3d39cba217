"""Child processes of one run (plant, firmware) and the LCM address they share."""

import os
import signal
import socket
import subprocess
import time
from pathlib import Path

GROUP = "239.255.76.67"


def free_udp_port() -> int:
    """A UDP port no socket holds now; with the run's own prefix, parallel runs never cross."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("", 0))
        return s.getsockname()[1]


def lcm_url(port: int) -> str:
    # A deep socket buffer absorbs the bursts while a receiver is descheduled.
    return f"udpm://{GROUP}:{port}?ttl=0&recv_buf_size=4194304"


def _socket_inodes(pid: int) -> set:
    inodes = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if link.startswith("socket:["):
                inodes.add(link[8:-1])
    except OSError:
        pass
    return inodes


def _udp_inodes_on(port: int) -> set:
    inodes = set()
    try:
        with open("/proc/net/udp") as f:
            next(f)
            for line in f:
                cols = line.split()
                if int(cols[1].split(":")[1], 16) == port:
                    inodes.add(cols[9])
    except OSError:
        pass
    return inodes


def wait_listening(proc: subprocess.Popen, port: int, timeout_s: float) -> bool:
    """True once `proc` holds a UDP socket bound to `port` (its LCM subscription is live)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        if _socket_inodes(proc.pid) & _udp_inodes_on(port):
            return True
        time.sleep(0.005)
    return False


def lockstep_cpu() -> int | None:
    """The core that the plant and the firmware share. Lock-step hands control back and forth
    every step, and waking a process on the same core is several times cheaper than across
    cores; other work is left the remaining cores."""
    cpus = sorted(os.sched_getaffinity(0))
    return cpus[-1] if len(cpus) > 1 else None


def _lockstep_sched(cpu: int) -> None:
    """Pins to `cpu`, under SCHED_BATCH: without wake-up preemption, a process that publishes
    runs on until it blocks, so the receivers read its messages in one wake-up, not one each."""
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))


def describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


class Child:
    """A named child process whose stderr goes to a file in the run directory."""

    def __init__(
        self,
        name: str,
        argv: list,
        err_path: Path,
        stdout=subprocess.DEVNULL,
        cpu: int | None = None,
    ):
        self.name = name
        self.argv = [str(a) for a in argv]
        self.err_path = err_path
        self._err = open(err_path, "wb")
        self.proc = subprocess.Popen(
            self.argv,
            stdin=subprocess.DEVNULL,
            stdout=stdout,
            stderr=self._err,
            preexec_fn=(lambda: _lockstep_sched(cpu)) if cpu is not None else None,
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def poll(self):
        return self.proc.poll()

    def last_error_line(self) -> str:
        self._err.flush()
        try:
            lines = [l for l in self.err_path.read_text(errors="replace").splitlines() if l.strip()]
        except OSError:
            return ""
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
