import math
import subprocess
import sys
from pathlib import Path

import lcm
import pytest

from omnitrack.messages import lcmtypes

ROOT = Path(__file__).resolve().parents[2]


def omnitrack(*args):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )


def write_log(path, steps=1000, skip=(), reorder=(), unknown=False):
    """A log with the bench's channels: sensors, telemetry and plant state of `steps` steps.

    skip: steps left out; reorder: steps whose messages are written after the next step's.
    """
    t = lcmtypes.load()
    log = lcm.EventLog(str(path), "w", overwrite=True)
    held = []
    for k in range(steps):
        if k in skip:
            continue
        s = t.sensors_t()
        s.utime, s.seq, s.encoder = k * 1000, k, [k, -k, 2 * k]
        tel = t.telemetry_t()
        tel.utime, tel.seq = k * 1000, k
        tel.x_d = [math.cos(k / 200), math.sin(k / 200), 0.25 * math.sin(k / 50)]
        tel.x_est = [0.99 * v for v in tel.x_d]
        tel.e = [0.01 * math.sin(k / 30), -0.02 * math.cos(k / 40), 0.003 * k / steps]
        tel.u = [0.5 * math.sin(k / 70), 1.5 * math.cos(k / 90), -0.2]
        tel.duty = [max(-1.0, min(1.0, v)) for v in tel.u]
        p = t.plant_state_t()
        p.utime, p.seq = k * 1000 + 1000, k
        p.x = [1.01 * math.cos(k / 200), 0.98 * math.sin(k / 200), 0.0]
        batch = [("R_SENSORS", s), ("R_TELEMETRY", tel), ("R_PLANT", p)]
        if k in reorder:
            held = batch
            continue
        for channel, msg in batch + held:
            log.write_event(k * 1000 + 10, channel, msg.encode())
        held = []
    if unknown:
        log.write_event(steps * 1000, "R_MYSTERY", b"\x01\x02\x03\x04\x05\x06\x07\x08payload")
    log.close()
    return path


@pytest.fixture
def synthetic_log(tmp_path):
    return write_log(tmp_path / "run.lcmlog")
