"""`make bench-campaign`: the first draws of the paper-uncertainty campaign (SIL) on a local Dask
cluster of two single-threaded workers, into a fresh directory: runs per minute, and the workers'
CPU utilisation, the CPU time of the runs' processes over the two workers' wall time (the
cluster's start included)."""

import json
import shutil
import sys
import time
from pathlib import Path

from omnitrack.campaign import engine
from omnitrack.campaign.spec import load_campaign

TARGET = 0.90
WORKERS = 2


def _cpu_ticks():
    """(busy, total) jiffies of the whole machine, from /proc/stat."""
    fields = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = fields[3] + fields[4]  # idle, iowait
    return sum(fields) - idle, sum(fields)


def main(out: Path, draws: int) -> int:
    campaign = load_campaign(Path("hil/campaigns/paper-uncertainty.toml"))
    shutil.rmtree(out, ignore_errors=True)
    busy0, total0 = _cpu_ticks()
    t0 = time.monotonic()
    outcome = engine.run(campaign, out, draws=draws, workers=WORKERS)
    wall = time.monotonic() - t0
    busy1, total1 = _cpu_ticks()
    machine = (busy1 - busy0) / (total1 - total0)
    rows = outcome.rows
    cpu = sum(r["cpu_s"] or 0.0 for r in rows)
    busy = sum(r["wall_s"] or 0.0 for r in rows)
    bad = [r for r in rows if r["status"] != "ok"]
    print(
        f"{campaign.name}, first {draws} draws: {len(rows)} runs on {WORKERS} workers "
        f"({len(bad)} not ok) in {wall:.1f} s"
    )
    print(f"  runs per minute          {60 * len(rows) / wall:7.1f}")
    print(
        f"  CPU utilisation          {100 * cpu / (WORKERS * wall):7.1f} %   (target "
        f"{100 * TARGET:.0f} %; {cpu:.1f} CPU-s of the runs over {WORKERS} x {wall:.1f} s)"
    )
    print(
        f"  of which in runs         {100 * busy / (WORKERS * wall):7.1f} %   (the workers' "
        f"time inside a run; the rest is the cluster's start and hand-over)"
    )
    print(
        f"  CPU within a run         {100 * cpu / busy:7.1f} %   (the runs' CPU time over "
        f"their wall time)"
    )
    print(
        f"  machine busy             {100 * machine:7.1f} %   (all processes: the runs, Dask's "
        f"own and any other job; the cores were idle the rest of the time)"
    )
    _split(out, rows)
    return 0


def _split(out: Path, rows) -> None:
    """Where a run's wall time goes, from each run's timing.json beside the campaign's rows."""
    parts = {k: 0.0 for k in ("start", "setup", "firmware", "plant", "loop", "score")}
    n = 0
    for r in rows:
        path = out / "runs" / r["run_id"] / "timing.json"
        if r["wall_s"] is None or not path.is_file():
            continue
        t = json.loads(path.read_text())
        loop, sil = t.get("plant_loop_wall_s") or 0.0, t.get("sil") or {}
        fw, pl = (sil.get(k, 0.0) for k in ("firmware_s", "plant_s"))
        score = t.get("score_s") or 0.0
        parts["start"] += r["wall_s"] - t["wall_s"] - score
        parts["setup"] += t["wall_s"] - loop
        parts["firmware"] += fw
        parts["plant"] += pl
        parts["loop"] += loop - fw - pl
        parts["score"] += score
        n += 1
    if not n:
        return
    total = sum(parts.values())
    names = {
        "start": "the run's process: its fork by the launcher, the task's hand-over",
        "setup": "the bench: processes started and stopped, the run's messages",
        "firmware": "the firmware's steps (SIL: in the plant's process)",
        "plant": "the plant model's integration",
        "loop": "the rest of the plant's loop: samples, replies decoded, the log, the bus",
        "score": "scoring the log (logs/metrics.py)",
    }
    print(f"  where a run's time goes, mean of {n} runs ({total / n:.2f} s each):")
    for key, value in parts.items():
        print(f"    {value / n:7.2f} s {100 * value / total:5.1f} %  {names[key]}")


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "build/bench-campaign")
    sys.exit(main(out, int(sys.argv[2]) if len(sys.argv) > 2 else 10))
