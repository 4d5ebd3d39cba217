"""A campaign whose Dask worker, nanny or scheduler is SIGKILLed in the middle of a run: the
run's process, plant and firmware die with it within a bounded time, every run is scored once,
in a directory that no late writer touches, and a campaign run again over the same DIR adds
nothing. The campaign's processes carry a mark in their environment, so that /proc tells them
from those of other campaigns on the machine."""

import contextlib
import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_support import FIRMWARE, PLANT, ROOT, RUN_NAME, stderr_of

SMOKE = ROOT / "hil" / "campaigns" / "smoke.toml"
DASK = Path(sys.executable).parent / "dask"
MARK = "OMNITRACK_TEST_CAMPAIGN"
RUN_PROGRAMS = (PLANT.name, FIRMWARE.name)  # and the run processes, named RUN_NAME
DEATH_S = 10.0  # the longest a run's process may outlive its worker, on a loaded machine
RUNS = 4  # two draws, each for both controllers


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_until(predicate, timeout_s: float, every_s: float = 0.02) -> bool:
    """Polls `predicate` until it holds or `timeout_s` passes; whether it held."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(every_s)
    return True


@dataclasses.dataclass(frozen=True)
class Proc:
    pid: int
    ppid: int
    start: int  # clock ticks after boot: with the pid, names one process even if pids wrap
    argv: str
    marked: bool
    comm: str  # a run's process is RUN_NAME, its command line its launcher's
    stderr: str  # where it writes its stderr: a run's process, its try's child.stderr.txt


def _read(pid: int, mark: str) -> Proc | None:
    """The process `pid`, or None if it is gone or a zombie (its memory, and files, released)."""
    base = Path("/proc") / str(pid)
    try:
        fields = (base / "stat").read_text().rsplit(")", 1)[1].split()
        argv = (base / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        environ = (base / "environ").read_bytes().split(b"\0")
        comm = (base / "comm").read_text().strip()
    except OSError:
        return None
    if fields[0] in ("Z", "X"):
        return None
    marked = f"{MARK}={mark}".encode() in environ
    return Proc(pid, int(fields[1]), int(fields[19]), argv, marked, comm, stderr_of(pid))


def _processes(mark: str) -> list:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            proc = _read(int(entry.name), mark)
            if proc is not None:
                found.append(proc)
    return found


def _leftovers(out: Path, mark: str, every_marked: bool = False) -> list:
    """The processes of the campaign's runs still there: any naming its DIR or writing its
    stderr there, and its run processes, plants and firmware (or, with `every_marked`, any
    process it started). A worker's launcher is the worker's: it lives as long as the worker."""
    return [
        p
        for p in _processes(mark)
        if str(out) in p.argv
        or p.stderr.startswith(str(out))
        or (
            p.marked
            and (every_marked or p.comm == RUN_NAME or any(name in p.argv for name in RUN_PROGRAMS))
        )
    ]


def _alive(procs) -> list:
    return [p for p in procs if (q := _read(p.pid, "")) is not None and q.start == p.start]


def _run_in_full(out: Path, mark: str, timeout_s: float = 120.0):
    """A run's process once its plant and firmware are both up, with them: (child, [plant,
    firmware]). None if no run got there in time."""
    found = None

    def look():
        nonlocal found
        procs = _processes(mark)
        for child in procs:
            if child.comm == RUN_NAME and child.stderr.startswith(str(out)):
                under = [p for p in procs if p.ppid == child.pid and p.marked]
                names = {n for p in under for n in (PLANT.name, FIRMWARE.name) if n in p.argv}
                if len(names) == 2:
                    found = (child, under)
                    return True
        return False

    _wait_until(look, timeout_s)
    return found


def _lineage(child: Proc, mark: str) -> tuple:
    """(launcher, worker) of a run's process: the worker's fork server forked it."""
    launcher = _read(child.ppid, mark)
    assert launcher is not None and "omnitrack.campaign.launcher" in launcher.argv, launcher
    worker = _read(launcher.ppid, mark)
    assert worker is not None
    return launcher, worker


def _campaign(mark: str, *args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "omnitrack", "campaign", *map(str, args)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, MARK: mark},
        **kw,
    )


def _campaign_file(tmp_path: Path) -> Path:
    """The smoke campaign, 4 s of the circle a run: the plant and firmware of a run are up long
    enough to be found and killed."""
    text = SMOKE.read_text().replace("duration_s = 2.0", "duration_s = 4.0")
    path = tmp_path / "death.toml"
    path.write_text(text)
    return path


def _files(out: Path) -> dict:
    """Every file of the committed runs, with its size and time of last change."""
    return {
        p.relative_to(out): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in (out / "runs").glob("*/*")
        if not p.parent.name.startswith(".")
    }


def _records(out: Path) -> dict:
    return {p.parent.name: json.loads(p.read_text()) for p in (out / "runs").glob("*/record.json")}


def _attempt_of(child: Proc) -> Path:
    """The directory of the try that `child` ran: its child.stderr.txt's."""
    return Path(child.stderr).parent


@dataclasses.dataclass
class Cluster:
    address: str
    scheduler: subprocess.Popen
    nannies: list  # the `dask worker` processes: each is its worker's nanny
    mark: str


@pytest.fixture
def cluster(tmp_path, target):
    """A `dask scheduler` and two single-threaded `dask worker` processes on 127.0.0.1, marked;
    a task whose worker dies comes back to the client at once (allowed-failures 0)."""
    if target != "posix":
        pytest.skip("a campaign runs the posix firmware")
    mark = str(tmp_path)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "wb")
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0", MARK: mark}
    common = {
        "cwd": ROOT,
        "stdout": log,
        "stderr": subprocess.STDOUT,
        "start_new_session": True,
        "env": env,
    }
    scheduler = subprocess.Popen(
        [DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        **common,
    )
    worker = [DASK, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"]
    nannies = [subprocess.Popen([*worker, "--host", "127.0.0.1"], **common) for _ in range(2)]
    try:
        from dask.distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=300)
        yield Cluster(address, scheduler, nannies, mark)
    finally:
        for p in [*nannies, scheduler]:
            # the group, not the leader: what the test killed may have left members behind
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in [*nannies, scheduler]:
            try:
                p.wait(timeout=300)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        log.close()


def _assert_all_die(procs: list, what: str) -> None:
    t0 = time.monotonic()
    assert _wait_until(lambda: not _alive(procs), DEATH_S), (what, _alive(procs))
    print(f"{what}: the run's processes were gone {time.monotonic() - t0:.3f} s after")


def _assert_scored_once(out: Path, text: str, lost_try: Path) -> None:
    """Every run done once, ok, in its committed directory; the killed try left in its own."""
    line = text.splitlines()[0]
    assert line.startswith(
        f"{RUNS}/{RUNS} runs (0 done before): {RUNS} ok, 0 failed, 0 timed out, 0 errors, 0 lost, "
    ), text
    retried = int(line.split(" lost, ")[1].split()[0])
    records = _records(out)
    assert len(records) == RUNS and {r["status"] for r in records.values()} == {"ok"}
    assert sum(r["lost"] for r in records.values()) == retried >= 1
    for run_id, record in records.items():
        assert record["run_id"] == run_id
        assert json.loads((out / "runs" / run_id / "run.json").read_text())["run_id"] == run_id
        assert (out / "runs" / run_id / "metrics.json").is_file()
    # the lost try is still where it wrote, apart; its run was done again by another try
    assert lost_try.parent == out / "runs" / ".attempts" and lost_try.is_dir()
    assert records[json.loads((lost_try / "run.json").read_text())["run_id"]]["lost"] >= 1
    assert not list((out / "runs" / ".attempts").glob("*/record.json"))


def _assert_resume_adds_nothing(out: Path, mark: str, *args) -> None:
    before = _files(out)
    again = _campaign(mark, "run", *args, "--out", out)
    text, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    assert text.startswith(f"{RUNS}/{RUNS} runs ({RUNS} done before)"), text
    assert _files(out) == before


def _kill_mid_run(cluster: Cluster, tmp_path: Path, pick) -> None:
    """SIGKILLs the process that `pick` gives for a run's worker, while that run's plant and
    firmware are up."""
    path, out, mark = _campaign_file(tmp_path), tmp_path / "out", cluster.mark
    proc = _campaign(mark, "run", path, "--out", out, "--scheduler", cluster.address, "--runs", 2)
    found = _run_in_full(out, mark)
    assert found is not None, proc.communicate()
    child, under = found
    launcher, worker = _lineage(child, mark)
    assert worker.marked
    killed = pick(worker)
    os.kill(killed.pid, signal.SIGKILL)
    _assert_all_die([child, *under, launcher, worker], f"SIGKILL of pid {killed.pid}")
    text, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    files = _files(out)
    _assert_scored_once(out, text, _attempt_of(child))
    assert _wait_until(lambda: not _leftovers(out, mark), DEATH_S), _leftovers(out, mark)
    assert _files(out) == files  # no late writer touched a committed run
    _assert_resume_adds_nothing(out, mark, path, "--scheduler", cluster.address, "--runs", 2)


def test_a_worker_killed_mid_run_takes_its_run_with_it(tmp_path, cluster):
    _kill_mid_run(cluster, tmp_path, lambda worker: worker)


def test_a_nanny_killed_mid_run_takes_its_worker_and_run_with_it(tmp_path, cluster):
    def nanny(worker: Proc) -> Proc:
        assert worker.ppid in {n.pid for n in cluster.nannies}
        found = _read(worker.ppid, cluster.mark)
        assert found is not None
        return found

    _kill_mid_run(cluster, tmp_path, nanny)


def _assert_resumed(out: Path, mark: str, *args) -> None:
    """A campaign killed before its end, run again: only the runs not done run, those done
    stay as they were, and a third call adds nothing."""
    assert _wait_until(lambda: not _leftovers(out, mark), DEATH_S), _leftovers(out, mark)
    done, files = _records(out), _files(out)
    assert len(done) < RUNS
    # a try may hold a record.json and be uncommitted: the client died between the two
    again = _campaign(mark, "run", *args, "--out", out)
    text, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    assert text.startswith(
        f"{RUNS}/{RUNS} runs ({len(done)} done before): {RUNS - len(done)} ok, 0 failed, "
    ), text
    records = _records(out)
    assert len(records) == RUNS and {r["status"] for r in records.values()} == {"ok"}
    assert all(r["lost"] == 0 for r in records.values())  # the killed tries were no worker's
    assert all(records[k] == v for k, v in done.items())
    after = _files(out)
    assert all(after[f] == v for f, v in files.items())
    assert _wait_until(lambda: not _leftovers(out, mark), DEATH_S), _leftovers(out, mark)
    _assert_resume_adds_nothing(out, mark, *args)


def test_a_local_cluster_killed_with_its_scheduler_mid_run_resumes(tmp_path, target):
    """The local cluster's scheduler lives in the campaign's own process, with the client and
    the nannies: SIGKILLed, its worker processes and their runs go too."""
    if target != "posix":
        pytest.skip("a campaign runs the posix firmware")
    path, out, mark = _campaign_file(tmp_path), tmp_path / "out", str(tmp_path)
    args = (path, "--runs", 2, "--workers", 2)
    proc = _campaign(mark, "run", *args, "--out", out)
    found = _run_in_full(out, mark)
    assert found is not None, proc.communicate()
    child, under = found
    launcher, worker = _lineage(child, mark)
    assert worker.ppid == proc.pid
    proc.kill()
    proc.wait(timeout=300)  # not communicate: its workers hold its pipes until they are gone
    _assert_all_die([child, *under, launcher, worker], "SIGKILL of the campaign")
    proc.stdout.close()
    proc.stderr.close()

    def left():
        return _leftovers(out, mark, every_marked=True)

    assert _wait_until(lambda: not left(), DEATH_S), left()
    lost_try = _attempt_of(child)
    assert lost_try.is_dir() and not (lost_try / "record.json").exists()
    _assert_resumed(out, mark, *args)


def test_a_campaign_whose_scheduler_is_killed_ends_and_resumes(tmp_path, cluster):
    """The workers close once their scheduler is gone, and their runs with them; the client,
    whose futures the lost connection cancelled, ends the campaign rather than wait for ever or
    count the runs as tries lost to workers."""
    path, out, mark = _campaign_file(tmp_path), tmp_path / "out", cluster.mark
    proc = _campaign(mark, "run", path, "--out", out, "--scheduler", cluster.address, "--runs", 2)
    found = _run_in_full(out, mark)
    assert found is not None, proc.communicate()
    cluster.scheduler.kill()
    text, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, (text, err)
    assert f"error: lost the Dask scheduler {cluster.address}: run the campaign again" in err
    for nanny in cluster.nannies:
        nanny.wait(timeout=300)  # it closes once its scheduler is gone
    lost_try = _attempt_of(found[0])
    assert lost_try.is_dir() and not (lost_try / "record.json").exists()
    _assert_resumed(out, mark, path, "--runs", 2, "--workers", 2)


def test_a_child_dies_with_the_process_that_started_it(tmp_path):
    script = (
        "import sys, time; from pathlib import Path; from omnitrack.hil import processes; "
        "c = processes.Child('sleeper', ['sleep', '600'], Path(sys.argv[1])); "
        "print(c.pid, flush=True); time.sleep(600)"
    )
    parent = subprocess.Popen(
        [sys.executable, "-c", script, tmp_path / "err.txt"], stdout=subprocess.PIPE, text=True
    )
    sleeper = _read(int(parent.stdout.readline()), "")
    assert sleeper is not None and sleeper.ppid == parent.pid
    parent.kill()
    parent.communicate(timeout=300)
    _assert_all_die([sleeper], "SIGKILL of a Child's parent")


def test_a_process_whose_parent_is_gone_before_it_asks_dies_at_once():
    # as if adopted before it asked: the parent it names is not the one it has
    script = "from omnitrack.hil import processes; processes.die_with_parent(1); print('alive')"
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == -signal.SIGKILL and proc.stdout == "", proc.stderr
