"""A log that is no regular file (a FIFO with no writer, /dev/zero, a directory) is refused at
once by every `omnitrack log` command, LCM or CAN; and no export leaves a temporary file behind,
whatever stops it."""

import json
import os
import stat
import subprocess
import sys

import pytest

from hostile_support import no_temporaries, omnitrack_here, write_can_log
from log_support import ROOT, write_log

COMMANDS = (
    ["info"],
    ["metrics"],
    ["plot", "-o", "{out}/p.png"],
    ["export", "-o", "{out}/csv"],
    ["export", "--format", "parquet", "-o", "{out}/pq"],
    ["export", "--format", "mcap", "-o", "{out}/run.mcap"],
)


# Every command line in one process of its own, so that a read that blocks (or runs on) fails the
# test by its timeout instead of hanging it, and the interpreter starts once.
_RUN_ALL = """
import contextlib, io, json, sys
from omnitrack import cli
results = []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        results.append([cli.main(argv), err.getvalue()])
print(json.dumps(results))
"""


def _refused_at_once(log, out, commands, text):
    argvs = [["log", cmd[0], str(log), *(a.format(out=out) for a in cmd[1:])] for cmd in commands]
    proc = subprocess.run(
        [sys.executable, "-c", _RUN_ALL, json.dumps(argvs)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    for argv, (status, stderr) in zip(argvs, json.loads(proc.stdout)):
        lines = stderr.strip().splitlines()
        assert status == 2, (argv, stderr)
        assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], lines
    assert no_temporaries(out) and not os.listdir(out), os.listdir(out)


@pytest.mark.parametrize("name", ["run.lcmlog", "run.can.log", "frames.blf"])
def test_a_fifo_without_a_writer_is_refused_at_once(tmp_path, name):
    fifo = tmp_path / name
    os.mkfifo(fifo)
    out = tmp_path / "out"
    out.mkdir()
    commands = COMMANDS if name.endswith(".lcmlog") else COMMANDS[::3] + COMMANDS[-1:]
    _refused_at_once(fifo, out, commands, "a FIFO")


@pytest.mark.parametrize("name", ["zero.lcmlog", "zero.log", "zero.asc", "zero.blf"])
def test_dev_zero_is_refused(tmp_path, name):
    link = tmp_path / name
    link.symlink_to("/dev/zero")
    out = tmp_path / "out"
    out.mkdir()
    commands = (["info"], ["export", "--format", "mcap", "-o", "{out}/run.mcap"])
    _refused_at_once(link, out, commands, "a device")


def test_a_directory_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("d.lcmlog", "d.log"):
        (tmp_path / name).mkdir()
        status, _, err = omnitrack_here("log", "info", tmp_path / name)
        assert status == 2 and "a directory" in err, err


def test_no_export_leaves_a_temporary_file(tmp_path):
    full = write_log(tmp_path / "full.lcmlog", steps=200).read_bytes()
    logs = {
        "garbage.lcmlog": b"not a log\n" * 20,
        "stub.lcmlog": bytes.fromhex("EDA1DA01") + bytes(5),
        "cut.lcmlog": full[: len(full) // 2 + 7],
        "cut.log": write_can_log(tmp_path / "g.log").read_bytes()[:-17] + b"\xff\n",
        "zero.blf": bytes(300),
    }
    for name, data in logs.items():
        (tmp_path / name).write_bytes(data)
        for fmt, target in (("csv", "csv"), ("parquet", "pq"), ("mcap", "run.mcap")):
            out = tmp_path / f"out-{name}"
            out.mkdir(exist_ok=True)
            status, _, err = omnitrack_here(
                "log", "export", tmp_path / name, "--format", fmt, "-o", out / target
            )
            assert status in (2, 3), (name, fmt, err)
            assert no_temporaries(out), (name, fmt, os.listdir(out))
            if (out / target).is_dir():
                assert no_temporaries(out / target), (name, fmt, os.listdir(out / target))


@pytest.mark.parametrize("what", ["fifo", "device"])
def test_an_output_that_is_no_regular_file_is_refused_and_left_as_it_was(tmp_path, what):
    # Written through a temporary file and a rename, an output named by a FIFO or a device
    # would have been replaced by a regular file: as root, /dev/full itself.
    log = write_log(tmp_path / "run.lcmlog", steps=200)
    out = tmp_path / "out"
    out.mkdir()
    targets = {
        "p.png": ["log", "plot", log, "-o"],
        "run.mcap": ["log", "export", log, "--format", "mcap", "-o"],
        "g.h": ["gains", "build", ROOT / "gains" / "paper_robot.toml", "--quiet", "-o"],
        "node.dbc": ["can", "dbc", "--node", "1", "-o"],
    }
    for name, argv in targets.items():
        target = out / name
        if what == "fifo":
            os.mkfifo(target)
        else:
            target.symlink_to("/dev/null")
        status, _, err = omnitrack_here(*argv, target)
        kind = "a FIFO" if what == "fifo" else "a device"
        assert status == 2 and err.startswith("error: ") and err.count("\n") == 1, (name, err)
        assert f"{kind}, not a file to write" in err, (name, err)
        if what == "fifo":
            assert stat.S_ISFIFO(os.lstat(target).st_mode), name
        else:
            assert os.readlink(target) == "/dev/null", name
        assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    assert sorted(os.listdir(out)) == sorted(targets)  # no temporary left
