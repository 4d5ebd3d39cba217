"""A campaign worker's fork server: `python -m omnitrack.campaign.launcher`, one per worker
thread, with the modules a run needs imported once. Each run is a fork of it that calls
omnitrack.campaign.child's main, so that a run starts in a few milliseconds, not the 0.3 s of
CPU that Python's start and the imports take (make bench-campaign).

It talks to its worker over its stdin and stdout, one line each way per message:
  worker:   [[ARG, ...], STDERR-FILE], as JSON: the arguments of child.main, and its stderr
  launcher: "started PID", then "ended STATUS CPU-SECONDS" once the run's process has exited
(STATUS as Popen.returncode gives it). A run's process is named omnitrack-run (its comm; its
command line is the launcher's), and writes its stderr to the try's child.stderr.txt. The
launcher exits when its stdin closes, and dies with its worker (PR_SET_PDEATHSIG), as each
run's process dies with it: no process of a run outlives its worker. A run's process leads a
process group of its own, killed whole by the worker at the run's timeout (task.py).
"""

import concurrent.futures.thread  # noqa: F401 - imported for the runs
import gc
import json
import os
import signal
import sys
import traceback

# What a run imports, imported here (CAN's cantools aside): a run's process inherits it.
from omnitrack.campaign import child
from omnitrack.errors import InputError
from omnitrack.hil import lcm_transport, processes, sil_transport  # noqa: F401
from omnitrack.logs import metrics, outcome, theorem1  # noqa: F401
from omnitrack.messages import lcmtypes

RUN_NAME = "omnitrack-run"


def _run(argv: list, stderr_path: str, launcher: int) -> int:
    """In the forked process: the run, its stdin and stdout /dev/null, its stderr the file."""
    os.setsid()
    processes.die_with_parent(launcher)
    processes.set_name(RUN_NAME)  # what ps and /proc/PID/comm show of a run's process
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGPIPE):
        signal.signal(sig, signal.SIG_DFL)
    null = os.open(os.devnull, os.O_RDWR)
    err = os.open(stderr_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o666)
    os.dup2(null, 0)
    os.dup2(null, 1)
    os.dup2(err, 2)
    os.close(null)
    os.close(err)
    try:
        return child.main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # noqa: BLE001 - reported as the run's process's would be
        traceback.print_exc()
        return 1


def _request(line: str) -> tuple[list, str] | None:
    """(argv, stderr_path) of a request line, or None if it is not one."""
    try:
        argv, stderr_path = json.loads(line)
    except ValueError:
        return None
    if not (isinstance(argv, list) and argv and isinstance(stderr_path, str) and stderr_path):
        return None
    if not all(isinstance(a, str) for a in argv):
        return None
    return argv, stderr_path


def serve(requests, replies) -> None:
    launcher = os.getpid()
    # the imported objects stay out of the collector's reach: a run's process does not copy
    # the pages they are on by walking them
    gc.freeze()
    for line in requests:
        request = _request(line)
        if request is None:
            replies.write("refused: not [[ARG, ...], STDERR-FILE]\n")
            replies.flush()
            continue
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                code = _run(request[0], request[1], launcher)
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code if 0 <= code <= 255 else 1)
        replies.write(f"started {pid}\n")
        replies.flush()
        _, wait_status, used = os.wait4(pid, 0)
        # Popen.returncode's convention: the exit code, or minus the signal that killed it
        status = os.waitstatus_to_exitcode(wait_status)
        replies.write(f"ended {status} {used.ru_utime + used.ru_stime!r}\n")
        replies.flush()


def main() -> int:
    # the worker's interrupt is for the worker: this process ends when its stdin closes
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        lcmtypes.load()  # the generated types, as every run loads them
    except InputError:
        pass  # not built: each run says so in its outcome
    print("ready", flush=True)
    serve(sys.stdin, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
