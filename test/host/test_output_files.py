"""What the CLIs write: with the mode the umask gives, all or nothing when a run writes several
files, and an OS error (a read-only folder, a folder in the way) as one line and exit 2, never
a traceback."""

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "gains" / "paper_robot.toml"


def gains(*args, umask=None):
    pre = (lambda: os.umask(umask)) if umask is not None else None
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", "gains", "build", ROBOT, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        preexec_fn=pre,
    )


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_outputs_follow_the_umask(tmp_path, umask):
    res = gains("-o", tmp_path / "g.h", "--report", tmp_path / "r.json", "--quiet", umask=umask)
    assert res.returncode == 0, res.stderr
    for name in ("g.h", "r.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~umask


def test_a_folder_in_the_way_leaves_every_output_as_it_was(tmp_path):
    header = tmp_path / "g.h"
    header.write_text("before\n")
    (tmp_path / "r.json").mkdir()
    res = gains("-o", header, "--report", tmp_path / "r.json", "--quiet")
    assert res.returncode == 2
    assert (
        res.stderr.count("\n") == 1 and res.stderr.startswith("error: ") and "r.json" in res.stderr
    )
    assert header.read_text() == "before\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.h", "r.json"]  # no temporary left


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_a_read_only_folder_is_one_line(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    res = gains("-o", ro / "g.h", "--quiet")
    assert res.returncode == 2 and res.stderr.count("\n") == 1
