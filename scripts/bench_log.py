"""`make bench-log`: events per second of `log info` and `log metrics` on one log, each as the
command takes it (a new process, start-up included) and split into its stages, and the MB/s of
its conversion to MCAP (`log export --format mcap`).

Usage: python scripts/bench_log.py LOG [REPEATS]

A script, not a module of the package: the in-process `log metrics` scores Theorem 1 with its
scenario's design, as the command does, which the logs layer cannot look up.
"""

import os
import subprocess
import sys
import tempfile
import time

from omnitrack.hil import target
from omnitrack.hil.scenario import design_of
from omnitrack.logs import info, metrics, run_record
from omnitrack.logs.metrics import compute_metrics
from omnitrack.logs.replay import result as replay_result
from omnitrack.logs.replay_process import Replay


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
    for command in ("info", "metrics"):
        argv = [sys.executable, "-m", "omnitrack", "log", command, path]
        wall = _best(lambda a=argv: subprocess.run(a, capture_output=True, check=True), repeats)
        print(
            f"omnitrack log {command:<8} {wall:6.2f} s  {n / wall:12,.0f} events/s  "
            f"(a new process each, best of {repeats})"
        )
    t_info = _best(lambda: info.log_info(path), repeats)
    replay = target.replay_of  # the command's: the host build at the log's PWM period
    t_metrics = _best(lambda: compute_metrics(path, design_of=design_of, replay=replay), repeats)
    t_read = _best(lambda: run_record.read_run(path), repeats)
    run = run_record.read_run(path)
    argv = replay(run.info)

    def replayed():
        return replay_result(Replay(argv, path, run.prefix, run.info.session))

    t_replay = _best(replayed, repeats)
    done = replayed()
    t_score = _best(lambda: metrics.score(run, path, design_of=design_of, replayed=done), repeats)
    steps = len(done.telemetry)
    print(f"  log info, in process:    {t_info:6.2f} s  {n / t_info:12,.0f} events/s")
    print(f"  log metrics, in process: {t_metrics:6.2f} s  {n / t_metrics:12,.0f} events/s")
    print(f"    reading the run (logs/run_record.py): {t_read:6.2f} s")
    print(
        f"    replaying its {steps} steps on the host build (logs/replay.py, beside the "
        f"reading): {t_replay:6.2f} s, {t_replay / max(steps, 1) * 1e6:.2f} us per step"
    )
    print(
        f"    scoring them (logs/metrics.py): {t_score:6.2f} s, "
        f"{t_score / max(steps, 1) * 1e6:.2f} us per step"
    )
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
