"""The bench's processes end with it: SIGINT or SIGTERM to `omnitrack hil run` stops the plant
and the firmware through the bench's own clean-up; after SIGKILL, which leaves the bench no
clean-up, they end by themselves (PR_SET_PDEATHSIG). No process is left, over either link."""

import os
import signal
import subprocess
import sys
import time

import pytest

from hil_support import ROOT, SCENARIOS, children


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("link", ["lcm", "can"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_no_process_outlives_the_bench(tmp_path, sig, link):
    bench = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "omnitrack",
            "hil",
            "run",
            SCENARIOS / "rose-paper.toml",
            "--link",
            link,
            "--realtime",
            "--out",
            tmp_path / "out",
            "--quiet",
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 20
    kids = []
    while time.monotonic() < deadline:
        kids = [
            pid
            for pid, argv in children(bench.pid)
            if any(a.endswith(("omnitrack-plant", "omnitrack-fw")) for a in argv)
        ]
        if len(kids) == 2:
            break
        time.sleep(0.05)
    assert len(kids) == 2, "the plant and the firmware did not both start"
    time.sleep(0.5)  # a run under way (real-time pacing keeps it going)
    bench.send_signal(sig)
    bench.wait(timeout=20)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(p) for p in kids):
        time.sleep(0.05)
    left = [p for p in kids if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert left == [], f"left running after {sig.name}: {left}"
    if sig != signal.SIGKILL:
        assert bench.returncode != 0
        err = bench.stderr.read()
        assert err.strip().splitlines()[-1].startswith("error: "), err
