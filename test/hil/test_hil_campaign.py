"""`omnitrack campaign run` on Dask: the shipped smoke campaign through a real `dask scheduler`
and two `dask worker` processes on 127.0.0.1, interrupted midway and run again (only the
missing runs run), a run killed at its timeout, and no process of a run left afterwards."""

import json
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_support import ROOT, is_run_process, stderr_of

SMOKE = ROOT / "hil" / "campaigns" / "smoke.toml"
DASK = Path(sys.executable).parent / "dask"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _processes_naming(text: str) -> list:
    """(pid, argv) of the processes whose command line names `text` (a run's directory), or
    whose stderr is a file in it (a run's process, forked by its launcher, and what it
    started)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                argv = (entry / "cmdline").read_bytes().decode(errors="replace")
            except OSError:
                continue
            if text in argv or stderr_of(int(entry.name)).startswith(text):
                found.append((int(entry.name), argv.replace("\0", " ")))
    return found


def _parent(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def _campaign(*args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "omnitrack", "campaign", *map(str, args)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


@pytest.fixture
def dask_cluster(tmp_path, target):
    """A `dask scheduler` and two single-threaded `dask worker` processes on 127.0.0.1; a
    task whose worker dies comes back to the client at once (allowed-failures 0)."""
    if target != "posix":
        pytest.skip("a campaign runs the posix firmware")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "wb")
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}
    common = {
        "cwd": ROOT,
        "stdout": log,
        "stderr": subprocess.STDOUT,
        "start_new_session": True,
        "env": env,
    }
    procs = [
        subprocess.Popen(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            **common,
        )
    ]
    try:
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        DASK,
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ],
                    **common,
                )
            )
        from dask.distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=300)
        yield address
    finally:
        for p in reversed(procs):
            os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=300)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        log.close()


def _records(out: Path) -> dict:
    return {p.parent.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*/record.json")}


def test_smoke_campaign_on_two_dask_workers_resumes_with_only_the_missing_runs(
    tmp_path, dask_cluster
):
    # four of the smoke campaign's draws, each for both controllers: eight runs
    draws, total = 4, 8
    some = ["--runs", str(draws)]
    out = tmp_path / "smoke"
    first = _campaign("run", SMOKE, "--out", out, "--scheduler", dask_cluster, *some)
    deadline = time.monotonic() + 600
    while len(_records(out)) < 3 and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    assert first.poll() is None, first.communicate()
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=300)
    assert first.returncode == 130, err
    done = _records(out)
    assert 3 <= len(done) < total
    # what ended before the interrupt is in the tables already
    import pyarrow.parquet as pq

    assert pq.read_table(out / "runs.parquet").num_rows == len(done)

    t0 = time.time_ns()
    second = _campaign("run", SMOKE, "--out", out, "--scheduler", dask_cluster, *some)
    text, err = second.communicate(timeout=300)
    assert second.returncode == 0, err
    assert f"{total}/{total} runs ({len(done)} done before): {total - len(done)} ok" in text, text
    after = _records(out)
    assert len(after) == total
    assert {k: after[k] for k in done} == done  # the runs done before did not run again
    assert all(after[k] >= t0 for k in after if k not in done)

    rows = pq.read_table(out / "runs.parquet").to_pylist()
    assert len(rows) == total and {r["status"] for r in rows} == {"ok"}
    assert {r["controller"] for r in rows} == {"robust", "nonrobust"}
    assert all(r["m.steps"] == 2000 and r["lost"] == 0 for r in rows)
    assert len({r["p.load_mass_kg"] for r in rows}) == draws  # each draw for both
    summary = json.loads((out / "summary.json").read_text())
    for c in ("robust", "nonrobust"):
        e = summary["controllers"][c]
        assert (e["runs"], e["ok"], e["failures"], e["diverged"]) == (draws, draws, 0, 0)
        m = e["metrics"]["mean_position_error_m"]
        assert 0 < m["p50"] <= m["p95"] <= m["p99"] <= m["max"]

    # a third call has nothing to run, and needs no cluster for it
    third = _campaign("run", SMOKE, "--out", out, "--scheduler", "tcp://127.0.0.1:1", *some)
    text, err = third.communicate(timeout=120)
    assert third.returncode == 0, err
    assert f"{total}/{total} runs ({total} done before)" in text
    assert _records(out) == after

    shown = _campaign("summary", out)
    text, err = shown.communicate(timeout=300)
    assert shown.returncode == 0, err
    assert f"robust: {draws} runs, {draws} ok, 0 failed" in text
    assert "mean_position_error_m" in text
    assert _processes_naming(str(tmp_path / "smoke" / "runs")) == []


def test_a_run_whose_worker_dies_is_run_again_and_counted_apart(tmp_path, dask_cluster):
    text = SMOKE.read_text().replace("duration_s = 2.0", "duration_s = 6.0")
    path = tmp_path / "lost.toml"
    path.write_text(text)
    out = tmp_path / "lost"
    proc = _campaign("run", path, "--out", out, "--scheduler", dask_cluster, "--runs", "2")
    deadline = time.monotonic() + 120
    victim = None
    while victim is None and time.monotonic() < deadline:
        for pid, _ in _processes_naming(str(out)):
            if is_run_process(pid):
                victim = pid
                break
        time.sleep(0.05)
    assert victim is not None, proc.communicate()
    # the run's process, forked by its worker's launcher
    launcher = _parent(victim)
    assert b"omnitrack.campaign.launcher" in Path(f"/proc/{launcher}/cmdline").read_bytes()
    worker = _parent(launcher)
    os.kill(worker, signal.SIGKILL)  # the worker process; its nanny starts another
    text, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    # every task the dead worker held, started or queued, was sent again
    line = text.splitlines()[0]
    assert line.startswith(
        "4/4 runs (0 done before): 4 ok, 0 failed, 0 timed out, 0 errors, 0 lost, "
    )
    retried = int(line.split(" lost, ")[1].split()[0])
    assert retried >= 1
    summary = json.loads((out / "summary.json").read_text())["controllers"]
    assert sum(e["lost_tries"] for e in summary.values()) == retried
    assert all(e["failures"] == 0 for e in summary.values())
    deadline = time.monotonic() + 120
    while _processes_naming(str(out)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _processes_naming(str(out)) == []


def test_an_interrupted_campaign_on_the_local_cluster_leaves_no_process(tmp_path, target):
    if target != "posix":
        pytest.skip("a campaign runs the posix firmware")
    out = tmp_path / "local"
    proc = _campaign("run", SMOKE, "--out", out, "--workers", "2")
    deadline = time.monotonic() + 600
    while len(_records(out)) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    deadline = time.monotonic() + 120
    while _processes_naming(str(out)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _processes_naming(str(out)) == []


def test_a_run_past_its_timeout_is_killed_with_its_processes(tmp_path, target):
    if target != "posix":
        pytest.skip("a campaign runs the posix firmware")
    text = SMOKE.read_text().replace("timeout_s = 60.0", "timeout_s = 1.5")
    text = text.replace("duration_s = 2.0", "duration_s = 600.0")
    path = tmp_path / "slow.toml"
    path.write_text(text)
    out = tmp_path / "slow"
    proc = _campaign("run", path, "--out", out, "--runs", "1", "--workers", "1", "--quiet")
    text, err = proc.communicate(timeout=180)
    assert proc.returncode == 1, err
    assert "2/2 runs (0 done before): 0 ok, 0 failed, 2 timed out" in text
    assert "the campaign did not pass: too few robust, nonrobust runs ok" in err
    assert "pass: robust: 0 of 1 runs ok, at least 100 % needed: NOT held" in text
    rows = json.loads((out / "summary.json").read_text())["controllers"]
    assert rows["robust"]["timeout"] == rows["nonrobust"]["timeout"] == 1
    assert _processes_naming(str(out)) == []


def test_the_progress_line_is_drawn_on_a_terminal_only(tmp_path, target):
    if target != "posix":
        pytest.skip("a campaign runs the posix firmware")
    if shutil.which("script") is None:
        pytest.skip("needs script(1) for a terminal")
    cmd = shlex.join(
        [
            sys.executable,
            "-m",
            "omnitrack",
            "campaign",
            "run",
            str(SMOKE),
            "--out",
            str(tmp_path / "tty"),
            "--runs",
            "1",
            "--workers",
            "1",
        ]
    )
    proc = subprocess.run(
        ["script", "-qec", cmd, "/dev/null"],
        cwd=ROOT,
        capture_output=True,
        timeout=180,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # the line is redrawn in place: a carriage return, not a line feed, before each run's count
    assert b"\r1/2 runs (0 done before): 1 ok" in proc.stdout
    assert b"\r2/2 runs (0 done before): 2 ok" in proc.stdout
    piped = _campaign("run", SMOKE, "--out", tmp_path / "pipe", "--runs", "1", "--workers", "1")
    text, err = piped.communicate(timeout=180)
    assert piped.returncode == 0, err
    assert "\r" not in text and text.startswith("2/2 runs (0 done before): 2 ok")


def _metrics(row: dict) -> dict:
    return {k: v for k, v in row.items() if k.startswith("m.") and not k.startswith("m.link.")}


def test_a_sil_campaign_scores_as_the_lcm_one_and_its_worst_runs_reproduce_alone(tmp_path, target):
    if target != "posix":
        pytest.skip("a campaign runs the posix firmware")
    import pyarrow.parquet as pq

    base = SMOKE.read_text()
    assert 'link = "lcm"' in base
    outs = {}
    for link, keep in (("sil", "false"), ("lcm", "true")):
        path = tmp_path / f"{link}.toml"
        path.write_text(base.replace('link = "lcm"', f'link = "{link}"\nkeep_logs = {keep}'))
        outs[link] = tmp_path / link
        proc = _campaign("run", path, "--out", outs[link], "--runs", "2", "--workers", "2")
        text, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    rows = {
        link: {
            (r["index"], r["controller"]): r
            for r in pq.read_table(out / "runs.parquet").to_pylist()
        }
        for link, out in outs.items()
    }
    assert len(rows["sil"]) == 4 and rows["sil"].keys() == rows["lcm"].keys()
    for key, sil in rows["sil"].items():
        assert sil["link"] == "sil" and rows["lcm"][key]["link"] == "lcm"
        assert _metrics(sil) == _metrics(rows["lcm"][key]), key
    # the campaign keeps the metrics, and the logs only when asked to
    assert not list((outs["sil"] / "runs").glob("*/run.lcmlog"))
    assert len(list((outs["lcm"] / "runs").glob("*/run.lcmlog"))) == 4
    assert {p.name for p in (outs["sil"] / "plots").glob("*.png")} >= {
        "error_histogram.png",
        "error_vs_mass.png",
        "robust_vs_nonrobust.png",
    }

    summary = json.loads((outs["sil"] / "summary.json").read_text())["controllers"]
    for controller, entry in summary.items():
        worst = entry["worst"]
        assert len(worst) == 2
        errors = [w["mean_position_error_m"] for w in worst]
        assert errors == sorted(errors, reverse=True)
        # the command alone gives the campaign run's metrics, bit for bit
        args = shlex.split(worst[0]["command"])
        assert args[:3] == ["omnitrack", "hil", "run"]
        assert any(a.startswith("--start-pose=") for a in args)
        i = args.index("--out")
        args[i + 1] = str(tmp_path / "again" / controller)
        proc = subprocess.run(
            [sys.executable, "-m", *args, "--quiet"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
        again = json.loads((tmp_path / "again" / controller / "metrics.json").read_text())
        row = next(r for r in rows["sil"].values() if r["run_id"] == worst[0]["run_id"])
        assert again["mean_abs_error"] == [row[f"m.mean_abs_error.{a}"] for a in "xy"] + [
            row["m.mean_abs_error.theta"]
        ]
        assert again["energy_uRu"] == row["m.energy_uRu"]


def test_a_campaign_passes_on_the_runs_it_judges_and_reports_its_reference(tmp_path, target):
    """paper-uncertainty's first two draws: the second plant trips the non-robust law's tracking
    failsafe on both scenarios, as it should; the campaign judges the robust runs only."""
    if target != "posix":
        pytest.skip("a campaign runs the posix firmware")
    out = tmp_path / "pu"
    campaign = ROOT / "hil" / "campaigns" / "paper-uncertainty.toml"
    proc = _campaign("run", campaign, "--out", out, "--runs", "2", "--workers", "2", "--quiet")
    text, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, (text, err)
    assert "pass: robust: 4 of 4 runs ok, at least 99 % needed: held" in text
    assert "pass: nonrobust: a reference, not judged" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controllers"]["nonrobust"]["failed"] == 2
    assert summary["pass"]["held"] and summary["pass"]["reference"] == ["nonrobust"]
    # `campaign summary` gives the same verdict from runs.parquet and the campaign's pass table
    again = _campaign("summary", out)
    text, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    assert "pass: robust: 4 of 4 runs ok, at least 99 % needed: held" in text
    # a summary.json whose pass table is not one is refused in one line
    summary["campaign"]["pass"] = {"robust": 7}
    (out / "summary.json").write_text(json.dumps(summary))
    bad = _campaign("summary", out)
    text, err = bad.communicate(timeout=120)
    assert bad.returncode == 2 and err.count("\n") == 1, err
    assert "campaign.pass: not a table of controller = fraction in (0, 1]" in err
