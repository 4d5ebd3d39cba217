"""`make bench-sil`: rose-paper with the firmware inside the plant's process (--link sil) beside the
same run over LCM (the firmware as a process of its own), in one run of this script: the SIL
real-time factor, its compute bound, and the LCM bench's factor.

The compute bound is the simulated time over the time the firmware's steps and the plant's
integration take on their own, each timed inside the SIL run (timing.json's "sil"): what the
run would reach with nothing else in the loop (no log, no bus). The SIL factor is the plant
loop's: simulated time over the wall time of the stepping."""

import sys
from pathlib import Path

from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario

TARGET = 0.80  # of the compute bound


def main(out: Path) -> int:
    scenario = load_scenario(Path("hil/scenarios/rose-paper.toml"))
    results = {}
    for link in ("sil", "lcm"):
        req = Request(scenario=scenario, controller="robust", plant="changed", out_dir=out / link,
                      transport=link, plot=False)
        r = bench.run(req)
        if r.metrics is None or r.timing is None:
            print(f"error: the {link} run failed: {r.message}", file=sys.stderr)
            return 1
        results[link] = r
    sil, lcm = results["sil"], results["lcm"]
    simulated = sil.timing["simulated_s"]
    fig = sil.timing["sil"]
    loop = sil.timing["plant_loop_wall_s"]
    factor = simulated / loop
    bound = simulated / (fig["firmware_s"] + fig["plant_s"])
    print(f"rose-paper, robust, changed plant, {sil.metrics['steps']} steps at 1 kHz:")
    print(f"  SIL real-time factor   {factor:7.1f}x   (plant loop {loop:.3f} s; log written)")
    print(f"  compute bound          {bound:7.1f}x   (firmware {fig['firmware_s']:.3f} s + plant "
          f"{fig['plant_s']:.3f} s; the messages logged and the replies decoded in {fig['replies_s']:.3f} s)")
    print(f"  SIL / bound            {100 * factor / bound:7.1f} %   (target {100 * TARGET:.0f} %)")
    print(f"  LCM bench factor       {simulated / lcm.timing['plant_loop_wall_s']:7.1f}x   "
          f"(plant loop {lcm.timing['plant_loop_wall_s']:.3f} s)")
    print(f"  SIL / LCM              {lcm.timing['plant_loop_wall_s'] / loop:7.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "build/bench-sil")))
