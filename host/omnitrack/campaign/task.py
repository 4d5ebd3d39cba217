"""What a Dask worker runs for one try of a campaign run: the run's own process group, killed
whole at its timeout, in a directory of the try's own. Never raises for a run that failed: an
exception from here is the worker's, and the engine retries it (a lost worker) apart from runs
that failed their checks."""

import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from omnitrack import input_files
from omnitrack.errors import InputError
from omnitrack.hil import processes


class _Launcher:
    """A fork server (launcher.py) of this worker's, started with the runs' working directory
    and environment. It is started by a thread of its own that waits for it for as long as it
    lives, and dies with that thread (PR_SET_PDEATHSIG), so with the worker process."""

    def __init__(self, cwd: str, env: dict):
        self.key = _key(cwd, env)
        started: list = []
        ready = threading.Event()

        def hold():
            try:
                started.append(
                    subprocess.Popen(
                        [sys.executable, "-m", "omnitrack.campaign.launcher"],
                        cwd=cwd,
                        env={**os.environ, **env},
                        stdin=subprocess.PIPE,
                        stdout=subprocess.PIPE,
                        bufsize=0,  # unbuffered: a select on the pipe sees every reply
                        start_new_session=True,
                        preexec_fn=processes.dies_with_caller(),
                    )
                )
            except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
                started.append(exc)
            ready.set()
            if isinstance(started[0], subprocess.Popen):
                started[0].wait()

        threading.Thread(target=hold, name="omnitrack-launcher", daemon=True).start()
        ready.wait()
        if isinstance(started[0], BaseException):
            raise started[0]
        self.proc: subprocess.Popen = started[0]
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.requests, self.replies = self.proc.stdin, self.proc.stdout
        if self._reply(LAUNCHER_START_S) != "ready":
            self.close()
            raise RuntimeError("the run launcher did not start")

    def _reply(self, timeout_s: float | None) -> str | None:
        """The launcher's next line; None if none came in `timeout_s`. Raises if it is gone."""
        out = self.replies
        if timeout_s is not None and not select.select([out], [], [], max(timeout_s, 0.0))[0]:
            return None
        line = out.readline()
        if not line.endswith(b"\n"):
            raise RuntimeError(
                f"the run launcher {processes.describe_exit(self.proc.wait())} during a run"
            )
        return line.decode().strip()

    def start(self, argv: list, stderr_path: Path) -> "_Run":
        request = json.dumps([[*map(str, argv)], str(stderr_path)]) + "\n"
        try:
            self.requests.write(request.encode())
        except OSError:
            pass  # gone: its exit status is in what _reply raises
        started = self._reply(LAUNCHER_START_S)
        if started is None or not started.startswith("started "):
            raise RuntimeError(f"the run launcher did not start the run: {started!r}")
        return _Run(self, int(started.split()[1]))

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self.requests.close()
        self.replies.close()


class _Run:
    """A run's process, forked by a launcher: what the worker needs of a Popen."""

    def __init__(self, launcher: _Launcher, pid: int):
        self.launcher, self.pid = launcher, pid
        self.returncode: int | None = None
        self.cpu_s = 0.0

    def wait(self, timeout: float | None = None) -> int:
        if self.returncode is None:
            ended = self.launcher._reply(timeout)
            if ended is None:
                raise subprocess.TimeoutExpired("run", timeout or 0.0)
            _, status, cpu = ended.split()
            self.returncode, self.cpu_s = int(status), float(cpu)
        return self.returncode


# This process's idle launchers: a worker with several threads runs as many runs at once.
_idle: list = []
_idle_lock = threading.Lock()
LAUNCHER_START_S = 120.0  # its imports, on a loaded machine


def _key(cwd: str, env: dict) -> tuple:
    return cwd, tuple(sorted(env.items()))


def _take_launcher(cwd: str, env: dict) -> _Launcher:
    with _idle_lock:
        for launcher in list(_idle):
            _idle.remove(launcher)
            if launcher.key == _key(cwd, env) and launcher.proc.poll() is None:
                return launcher
            launcher.close()
    return _Launcher(cwd, env)


def _give_back(launcher: _Launcher) -> None:
    with _idle_lock:
        _idle.append(launcher)


def _kill_group(proc) -> None:
    for sig, grace in ((signal.SIGTERM, 8.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            continue
        # the leader is gone; any straggler of its group still gets the SIGKILL
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        break
    proc.wait()  # the launcher's reply, once the leader is gone (after at most a SIGKILL)


def execute(spec: dict, run_dir: str, cwd: str, env: dict, timeout_s: float) -> dict:
    """Runs one try of a campaign run in `run_dir`, made here and new: no two tries share a
    directory, so one whose worker was lost cannot write into the next one's (a try sent twice
    to the same directory raises, and is retried as the worker's fault). Returns the run's
    outcome with the wall and CPU time it took."""
    out = Path(run_dir)
    out.mkdir(parents=True, exist_ok=False)
    return _execute(spec, out, cwd, env, timeout_s)


def _execute(spec: dict, out: Path, cwd: str, env: dict, timeout_s: float) -> dict:
    (out / "run.json").write_text(json.dumps(spec, indent=2, sort_keys=True) + "\n")
    t0 = time.monotonic()
    launcher = _take_launcher(cwd, env)
    try:
        proc = launcher.start([out / "run.json"], out / "child.stderr.txt")
        try:
            proc.wait(timeout=timeout_s)
            timed_out = False
        except subprocess.TimeoutExpired:
            timed_out = True
        finally:
            _kill_group(proc)  # also after a normal exit: nothing of the group stays
    except BaseException:
        launcher.close()  # a launcher that failed once is not trusted with another run
        raise
    _give_back(launcher)
    wall = time.monotonic() - t0
    # what the run's process and the plant and firmware it waited for used
    cpu = proc.cpu_s
    if timed_out:
        return {
            "status": "timeout",
            "message": f"timed out after {timeout_s:g} s; its process group was killed",
            "metrics": None,
            "wall_s": wall,
            "cpu_s": cpu,
            "worker_pid": os.getpid(),
        }
    try:
        outcome = input_files.read_json(out / "outcome.json", "run outcome")
    except InputError:
        tail = input_files.tail_lines(out / "child.stderr.txt")
        outcome = {
            "status": "error",
            "message": f"the run's process exited with status {proc.returncode}"
            + (f": {tail[-1]}" if tail else ""),
            "metrics": None,
        }
    outcome.pop("timing", None)
    outcome["wall_s"] = wall
    outcome["cpu_s"] = cpu
    outcome["worker_pid"] = os.getpid()
    return outcome
