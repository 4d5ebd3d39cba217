"""Hostile LCM messages to the posix firmware: a length field that would wrap the generated
decoder's bounds check, a negative or huge string length, a truncated or oversized message,
random bytes under a real fingerprint. None crashes it or is acted on; each is counted; a run
then proceeds as if none had come."""

import random
import struct
import subprocess
import time

from omnitrack.hil.lcm_transport import free_udp_port, lcm_url
from omnitrack.hil.target import posix_firmware
from omnitrack.messages import lcmtypes, protocol


def hostile(types):
    """The messages every one of which is refused (utime, session, then the field at stake)."""
    path_fp = types.path_t._get_packed_fingerprint()
    run_fp = types.run_control_t._get_packed_fingerprint()
    sensors_fp = types.sensors_t._get_packed_fingerprint()
    # 84 bytes each: a count that wraps lcm-gen's bounds check, and one past the firmware's bound
    counts = (2**31 - 1, 2**30, -1, protocol.PATH_MAX_SEGMENTS + 1)
    out = [("PATH", path_fp + struct.pack(">qqi", 0, 0, n) + bytes(56)) for n in counts]
    out += [
        ("PATH", path_fp + struct.pack(">qqi", 0, 0, 2) + bytes(10)),  # two segments, short
        ("RUN", run_fp + struct.pack(">qqbi", 0, 0, 1, -1) + bytes(60)),  # string length -1
        ("RUN", run_fp + struct.pack(">qqbi", 0, 0, 1, 2**31 - 1) + bytes(60)),
        ("RUN", run_fp + struct.pack(">qqbi", 0, 0, 1, 3) + b"abc" + bytes(54)),  # no NUL
        ("SENSORS", sensors_fp + bytes(10)),  # truncated
        ("SENSORS", sensors_fp + bytes(40)),  # too long
    ]
    rng = random.Random(5)
    for _ in range(200):
        fp = rng.choice([path_fp, run_fp, sensors_fp])
        ch = {path_fp: "PATH", run_fp: "RUN", sensors_fp: "SENSORS"}[fp]
        out.append((ch, fp + bytes(rng.getrandbits(8) for _ in range(rng.randrange(0, 200)))))
    return out


def test_hostile_messages_neither_crash_nor_steer_the_firmware():
    import lcm

    types = lcmtypes.load()
    url, prefix = lcm_url(free_udp_port()), "HOSTILE_"
    fw = subprocess.Popen(
        # Samples paced by hand: no link watchdog (its own tests: test/hil/test_hil_faults.py).
        [str(posix_firmware()), "--lcm-url", url, "--prefix", prefix, "--link-timeout-ms", "0"],
        stderr=subprocess.PIPE,
        text=True,
    )
    lc = lcm.LCM(url)
    replies = {}
    lc.subscribe(
        prefix + "ACTUATORS",
        lambda ch, data: replies.setdefault(types.actuators_t.decode(data).seq, data),
    )
    time.sleep(0.5)
    for ch, data in hostile(types):
        lc.publish(prefix + ch, data)
    time.sleep(0.2)
    assert fw.poll() is None, fw.stderr.read()
    # nothing configured it: a sample gets no answer
    s = types.sensors_t()
    s.utime, s.seq, s.encoder = 0, 0, [0, 0, 0]
    lc.publish(prefix + "SENSORS", s.encode())
    lc.handle_timeout(200)
    assert replies == {}
    run = types.run_control_t()
    run.command, run.scenario, run.robust, run.trajectory = 1, "after", 1, 2
    run.t0, run.start_time, run.u_limit, run.x0, run.steps = 150.0, 0.0, 1.0, [0.0, 0.0, 0.0], 5
    lc.publish(prefix + "RUN", run.encode())
    for k in range(5):
        s.seq, s.utime = k, k * 1000
        deadline = time.monotonic() + 2.0
        while k not in replies and time.monotonic() < deadline:
            lc.publish(prefix + "SENSORS", s.encode())
            lc.handle_timeout(50)
    assert sorted(replies) == list(range(5))
    assert all(types.actuators_t.decode(d).status & 0x8000 == 0 for d in replies.values())
    run.command = 2
    lc.publish(prefix + "RUN", run.encode())
    _, err = fw.communicate(timeout=5)
    assert fw.returncode == 0, err
    refused = int(err.split("lcm: ")[1].split()[0])
    assert refused >= 10, err
