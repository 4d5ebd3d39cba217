"""`make bench-hil`: the LCM lock-step bench on rose-paper (150 s at 1 kHz, the posix firmware as
a process of its own) and where a step's time goes, in one run of this script.

- The real-time factor, and the bounds this machine sets now: round trips between two processes
  on the run's core as bare UDP datagrams and as LCM messages (build/hil/omnitrack-pingpong),
  timed right after the run.
- The plant's loop: its integration, and its waits for the firmware's replies.
- The CPU time of the plant and the firmware, in user space and in the kernel (the bus's sends,
  receives and wake-ups), and how often each slept: every sleep costs a wake-up.
- The messages on the bus per step, from the run's log, and how many receivers each reaches."""

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

from omnitrack import builddir
from omnitrack.hil import bench, lcm_transport
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs.lcmlog import LcmLog

TARGET = 60.0  # real-time factor on a quiet machine
PLANT_EVERY = 10  # the plant's PLANT on the bus every 10th step (omnitrack-plant --plant-every)


def _bounds(cpu) -> dict:
    exe = builddir.build_dir() / "hil" / "omnitrack-pingpong"
    url = lcm_transport.lcm_url(lcm_transport.free_udp_port())
    argv = [str(exe), "--lcm-url", url, "--round-trips", "20000"]
    if cpu is not None:
        argv += ["--cpu", str(cpu)]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=300, check=False)
    if out.returncode != 0:
        raise SystemExit(f"error: {exe.name}: {out.stderr.strip() or out.returncode}")
    return json.loads(out.stdout)


def main(out: Path) -> int:
    scenario = load_scenario(Path("hil/scenarios/rose-paper.toml"))
    req = Request(
        scenario=scenario,
        controller="robust",
        plant="changed",
        out_dir=out,
        transport="lcm",
        plot=False,
    )
    r = bench.run(req)
    if r.metrics is None or r.timing is None:
        print(f"error: the run failed: {r.message}", file=sys.stderr)
        return 1
    t = r.timing
    steps, simulated = r.metrics["steps"], t["simulated_s"]
    loop_s = t["plant_loop_wall_s"]
    factor = simulated / loop_s
    period = simulated / steps
    bounds = _bounds(t.get("cpu"))
    udp, via_lcm = bounds["udp_round_trip_s"], bounds["lcm_round_trip_s"]

    def us(seconds):
        return 1e6 * seconds / steps

    where = f"on CPU {t['cpu']}" if t.get("cpu") is not None else "unpinned"
    print(
        f"rose-paper, robust, changed plant, {steps} steps at 1 kHz over LCM, plant and firmware {where}:"
    )
    print(
        f"  real-time factor        {factor:6.1f}x   ({us(loop_s):.1f} us a step; target {TARGET:.0f}x)"
    )
    print(
        f"  bounds on this machine  UDP round trip {1e6 * udp:.1f} us ({period / udp:.0f}x), "
        f"LCM round trip {1e6 * via_lcm:.1f} us ({period / via_lcm:.1f}x), {where}"
    )
    print(f"  bench / LCM bound       {factor / (period / via_lcm):6.2f}")
    loop = t.get("plant_loop")
    if loop:
        rest = loop_s - loop["integrate_s"] - loop["wait_s"]
        print(
            f"  a step, us              plant integration {us(loop['integrate_s']):.1f}, waiting for "
            f"the reply {us(loop['wait_s']):.1f} (the firmware and the bus), the rest of the "
            f"plant's loop {us(rest):.1f} (sample, publish, log)"
        )
        fw = t.get("firmware_usage") or {}
        line = (
            f"  CPU a step, us          plant user {us(loop['user_s']):.1f} kernel "
            f"{us(loop['system_s']):.1f}"
        )
        if fw:
            line += f"; firmware user {us(fw['user_s']):.1f} kernel {us(fw['system_s']):.1f}"
        print(line + "  (kernel: the bus's sends, receives and wake-ups)")
        line = (
            f"  sleeps a step           plant {loop['sleeps'] / steps:.2f} (its loop "
            f"{loop['loop_sleeps'] / steps:.2f}, LCM's receive thread and the log's the rest)"
        )
        if fw:
            line += f"; firmware {fw['sleeps'] / steps:.2f}"
        print(line)
    log = LcmLog(out / "run.lcmlog") if (out / "run.lcmlog").is_file() else None
    if log is not None:
        count = Counter(log.channels[i] for i in log.channel_id.tolist())
        per = {name.rsplit("_", 1)[-1]: n for name, n in count.items()}
        on_bus = {k: per.get(k, 0) for k in ("SENSORS", "ACTUATORS", "TELEMETRY")}
        on_bus["PLANT"] = per.get("PLANT", 0) // PLANT_EVERY
        total = sum(on_bus.values()) / steps
        parts = ", ".join(f"{k} {v / steps:.2f}" for k, v in on_bus.items())
        print(
            f"  messages a step         {total:.2f} on the bus ({parts}); each reaches every "
            f"LCM receiver on the port, the plant's and the firmware's (2), its sender's too; "
            f"the log holds PLANT every step"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "build/bench-hil")))
