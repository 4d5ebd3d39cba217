"""An attacker on a running bench's LCM bus, for the tests that forge or garble its messages:
it finds the run as anybody on the host could (the plant's command line in /proc), and sends
while the bench runs in the test's own thread."""

import os
import threading
import time

from omnitrack.hil import bench


def own_plant(timeout_s: float = 20.0) -> list[bytes]:
    """The command line of this process's run's plant. Only a run of this process (the bench
    names its prefixes OT<pid>R<n>_): other runs on the machine, such as another test worker's,
    are not this test's to attack."""
    own = f"OT{os.getpid()}R".encode()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    argv = f.read().split(b"\0")
            except OSError:
                continue
            if argv[0].endswith(b"omnitrack-plant") and b"--prefix" in argv:
                if argv[argv.index(b"--prefix") + 1].startswith(own):
                    return argv
        time.sleep(0.01)
    raise AssertionError("no run to attack")


def own_run(timeout_s: float = 20.0) -> tuple[str, str]:
    """The plant's LCM URL and channel prefix of this process's run."""
    argv = own_plant(timeout_s)
    return argv[argv.index(b"--lcm-url") + 1].decode(), argv[argv.index(b"--prefix") + 1].decode()


def run_under_attack(req, attack):
    """bench.run(req) while attack(url, prefix, done) runs in a thread; `done` is set when the
    run has ended. An exception in the attacker fails the test. The request should be paced
    (pace=1), so that the attack overlaps the stepping however busy the machine is."""
    done = threading.Event()
    errors = []

    def attacker():
        try:
            attack(*own_run(), done)
        except Exception as exc:  # surfaced by the test, not lost in the thread
            errors.append(exc)

    t = threading.Thread(target=attacker, daemon=True)
    t.start()
    result = bench.run(req)
    done.set()
    t.join(timeout=10)
    assert not errors, errors
    return result
