"""What a Dask worker runs for one try of a campaign run: the run's own process group, killed
whole at its timeout, in a directory of the try's own. Never raises for a run that failed: an
exception from here is the worker's, and the engine retries it (a lost worker) apart from runs
that failed their checks."""

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

from omnitrack import input_files
from omnitrack.errors import InputError
from omnitrack.hil import processes


def _kill_group(proc: subprocess.Popen) -> None:
    for sig, grace in ((signal.SIGTERM, 8.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            continue
        # the leader is gone; any straggler of its group still gets the SIGKILL
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        return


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
    # The worker runs one task at a time, so what its children used meanwhile is this run's
    # (the run's process and the plant and firmware it waited for).
    used0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(out / "child.stderr.txt", "wb") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "omnitrack.campaign.child", str(out / "run.json")],
            cwd=cwd,
            env={**os.environ, **env},
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=err,
            start_new_session=True,
            # killed with this worker: its thread waits below for as long as the run lasts
            preexec_fn=processes.dies_with_caller(),
        )
        try:
            proc.wait(timeout=timeout_s)
            timed_out = False
        except subprocess.TimeoutExpired:
            timed_out = True
        finally:
            _kill_group(proc)  # also after a normal exit: nothing of the group stays
    wall = time.monotonic() - t0
    used1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (used1.ru_utime - used0.ru_utime) + (used1.ru_stime - used0.ru_stime)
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
