"""`omnitrack hil table5`: the four changed-plant runs, measured values beside the paper's, run
in parallel with each run on a core of its own."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_support import ROOT, children, hil_cli
from omnitrack.hil import table5
from omnitrack.hil.request import Status
from omnitrack.hil.target import posix_firmware


def test_table5_writes_the_measured_errors_beside_the_papers(tmp_path, target):
    proc = hil_cli("table5", "--out", tmp_path, "--duration", "2", "--target", target, "--quiet")
    assert proc.returncode == 0, proc.stderr
    table = json.loads((tmp_path / "table5.json").read_text())
    runs = {(r["scenario"], r["controller"]): r for r in table["runs"]}
    assert set(runs) == {
        (s, c) for s in ("rose-paper", "astroid-paper") for c in ("robust", "nonrobust")
    }
    assert [(r["scenario"], r["controller"]) for r in table["runs"]] == table5.RUNS
    assert runs["rose-paper", "robust"]["paper_mean_abs_error"] == [0.0066, 0.0068, 0.0314]
    assert runs["astroid-paper", "nonrobust"]["paper_mean_abs_error"] == [0.13, 0.16, 0.69]
    md = (tmp_path / "table5.md").read_text()
    for r in runs.values():
        assert r["plant"] == "changed" and r["ok"]
        measured = json.loads(open(r["metrics"]).read())
        assert r["mean_abs_error"] == measured["mean_abs_error"]
        assert r["energy_uRu"] == measured["energy_uRu"] > 0
        assert r["energy_electrical_J"] == measured["energy_electrical_J"] > 0
        for v in r["mean_abs_error"] + r["paper_mean_abs_error"]:
            assert f"{v:.4g}" in md


def _prefix(argv):
    return argv[argv.index("--prefix") + 1] if "--prefix" in argv else None


def test_parallel_runs_are_each_pinned_to_a_core_of_their_own(tmp_path, target):
    """Two runs at a time: while both go, each run's plant and target share one core, and the
    two runs' cores differ."""
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("a single core: nothing to pin apart")
    cmd = [sys.executable, "-m", "omnitrack", "hil", "table5", "--out", tmp_path]
    cmd += ["--duration", "5", "--target", target, "--jobs", "2", "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    together = []  # samples with two runs going: {prefix: cores of its processes}
    try:
        while proc.poll() is None:
            runs: dict = {}
            for pid, argv in children(proc.pid):
                try:
                    cores = frozenset(os.sched_getaffinity(pid))
                except OSError:
                    continue  # it has just exited
                runs.setdefault(_prefix(argv), []).append(cores)
            runs.pop(None, None)
            # both processes of both runs up, and pinned (the bench pins a child once it runs)
            if len(runs) == 2 and all(
                len(c) == 2 and all(len(s) == 1 for s in c) for c in runs.values()
            ):
                together.append(runs)
            time.sleep(0.005)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert together, "never saw two runs going at once"
    for runs in together:
        a, b = ({core for cores in c for core in cores} for c in runs.values())
        assert len(a) == len(b) == 1 and a != b, runs
    timings = [json.loads(p.read_text()) for p in sorted(Path(tmp_path).glob("*/timing.json"))]
    assert len(timings) == 4 and all(t["cpu"] is not None for t in timings)


def test_table5_names_the_gains_compiled_into_the_firmware(tmp_path):
    robots = sorted(Path("gains").glob("*.toml"))
    assert table5.compiled_gains(posix_firmware(), robots) == "gains/paper_robot.toml"
    stranger = tmp_path / "fw"
    stranger.write_bytes(b"\x7fELF no robot file's hash in here")
    assert table5.compiled_gains(stranger, robots) == "unknown"


def test_a_failed_run_ends_table5_with_its_cause(tmp_path):
    fw = tmp_path / "fw" / "dies"
    fw.parent.mkdir()
    fw.write_text("#!/bin/sh\necho 'error: no bridges here' >&2\nexit 4\n")
    fw.chmod(0o755)
    (fw.parent / "board.json").write_text((posix_firmware().parent / "board.json").read_text())
    out = tmp_path / "t5"
    outcome = table5.run(table5.requests(out, duration_s=0.5, firmware=fw), out, jobs=1)
    assert outcome.status is Status.FAILED and outcome.table is None
    assert outcome.message == (
        "rose-paper nonrobust/changed: the firmware exited with status 4 at start: no bridges here"
    )
    assert 1 <= len(outcome.results) < len(table5.RUNS)  # those not yet started are not
    assert not (out / "table5.json").exists()
    proc = hil_cli("table5", "--out", out, "--duration", "0.5", "--firmware", fw, "--jobs", "2")
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert proc.returncode == 1 and len(errors) == 1 and "Traceback" not in proc.stderr
    assert "the firmware exited with status 4 at start: no bridges here" in errors[0]
