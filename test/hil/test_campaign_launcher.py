"""The campaign worker's fork server (campaign/launcher.py): a run forked from it is a process of
its own session with the try's stderr, its exit status and CPU time come back, and a request
that is not one is refused with a line, not a crash."""

import json
import subprocess
import sys

import pytest

from hil_support import ROOT
from omnitrack.campaign import task


@pytest.fixture
def launcher():
    it = task._Launcher(str(ROOT), {})
    yield it
    it.close()


def test_a_run_of_a_missing_specification_reports_it_in_its_outcome(tmp_path, launcher):
    run = launcher.start([tmp_path / "run.json"], tmp_path / "child.stderr.txt")
    assert run.wait(timeout=120) == 0
    outcome = json.loads((tmp_path / "outcome.json").read_text())
    assert outcome["status"] == "error" and "run.json" in outcome["message"]
    assert run.cpu_s > 0.0


def test_the_launcher_serves_runs_one_after_another(tmp_path, launcher):
    pids = set()
    for i in range(3):
        where = tmp_path / str(i)
        where.mkdir()
        run = launcher.start([where / "run.json"], where / "child.stderr.txt")
        pids.add(run.pid)
        assert run.wait(timeout=120) == 0
        assert (where / "outcome.json").is_file() and (where / "child.stderr.txt").is_file()
    assert len(pids) == 3 and launcher.proc.poll() is None


def test_a_request_that_is_not_one_is_refused():
    proc = subprocess.run(
        [sys.executable, "-m", "omnitrack.campaign.launcher"],
        input='not json\n[["a"], 3]\n[[], "err"]\n',
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "ready" and len(lines) == 4
    assert all(line.startswith("refused: ") for line in lines[1:])


def test_a_launcher_gone_is_the_workers_error(tmp_path, launcher):
    launcher.proc.kill()
    launcher.proc.wait()
    with pytest.raises(RuntimeError, match="run launcher was killed by SIGKILL"):
        launcher.start([tmp_path / "run.json"], tmp_path / "child.stderr.txt")
