"""`make bench-log`: events per second of `log info` and `log metrics` on one log, and the MB/s
of its conversion to MCAP (`log export --format mcap`).

Usage: python -m omnitrack.logs.bench LOG [REPEATS]
"""

import os
import sys
import tempfile
import time

from omnitrack.logs import info
from omnitrack.logs.metrics import compute_metrics


def _best(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main(argv):
    path = argv[0]
    repeats = int(argv[1]) if len(argv) > 1 else 3
    channels, events = info.log_info(path)
    n = events.events
    span = info.as_dict(channels, events)["msg_span_s"]
    print(f"log: {path}: {n} events, {events.size / 1e6:.1f} MB, {span:.1f} s of simulated time")
    t_info = _best(lambda: info.log_info(path), repeats)
    t_metrics = _best(lambda: compute_metrics(path), repeats)
    print(f"log info:    {n / t_info:12,.0f} events/s  ({t_info:.2f} s, best of {repeats})")
    print(f"log metrics: {n / t_metrics:12,.0f} events/s  ({t_metrics:.2f} s, best of {repeats})")
    from omnitrack.logs.mcap_export import export_mcap

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "run.mcap")
        t_mcap = _best(lambda: export_mcap(path, out, warn=lambda m: None), 1)
        mcap_mb = os.path.getsize(out) / 1e6
    print(
        f"log export --format mcap: {events.size / 1e6 / t_mcap:8.1f} MB/s of LCM log "
        f"({t_mcap:.2f} s, {mcap_mb:.1f} MB of MCAP)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
