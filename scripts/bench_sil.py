"""`make bench-sil`: rose-paper with the firmware inside the plant's process (--link sil) beside the
same run over LCM (the firmware as a process of its own), in one run of this script: five SIL
runs' real-time factors against their compute bounds, the median share, and the LCM bench's
factor.

The compute bound is the simulated time over the time the firmware's steps and the plant's
integration take on their own, each timed inside the SIL run (timing.json's "sil"): what the
run would reach with nothing else in the loop (no log, no bus). The SIL factor is the plant
loop's: simulated time over the wall time of the stepping."""

import statistics
import sys
from pathlib import Path

from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario

TARGET = 0.85  # of the compute bound, on the median of RUNS
RUNS = 5


def _run(scenario, link: str, out: Path):
    req = Request(
        scenario=scenario,
        controller="robust",
        plant="changed",
        out_dir=out,
        transport=link,
        plot=False,
    )
    r = bench.run(req)
    if r.metrics is None or r.timing is None:
        raise SystemExit(f"error: the {link} run failed: {r.message}")
    return r


def main(out: Path) -> int:
    scenario = load_scenario(Path("hil/scenarios/rose-paper.toml"))
    sil_runs = [_run(scenario, "sil", out / f"sil-{i + 1}") for i in range(RUNS)]
    lcm = _run(scenario, "lcm", out / "lcm")
    simulated = sil_runs[0].timing["simulated_s"]
    print(f"rose-paper, robust, changed plant, {sil_runs[0].metrics['steps']} steps at 1 kHz:")
    shares = []
    for i, sil in enumerate(sil_runs):
        fig, loop = sil.timing["sil"], sil.timing["plant_loop_wall_s"]
        factor = simulated / loop
        bound = simulated / (fig["firmware_s"] + fig["plant_s"])
        shares.append(factor / bound)
        print(
            f"  SIL run {i + 1}: {factor:6.1f}x of a compute bound of {bound:6.1f}x ({100 * factor / bound:.1f} %;"
            f" plant loop {loop:.3f} s, firmware {fig['firmware_s']:.3f} s, plant {fig['plant_s']:.3f} s,"
            f" the rest {loop - fig['firmware_s'] - fig['plant_s']:.3f} s; log written)"
        )
    median = statistics.median(shares)
    loops = sorted(r.timing["plant_loop_wall_s"] for r in sil_runs)
    print(
        f"  SIL / bound, median of {RUNS}   {100 * median:5.1f} %   (target {100 * TARGET:.0f} %)"
    )
    lcm_loop = lcm.timing["plant_loop_wall_s"]
    print(f"  LCM bench factor       {simulated / lcm_loop:7.1f}x   (plant loop {lcm_loop:.3f} s)")
    print(
        f"  SIL / LCM              {lcm_loop / statistics.median(loops):7.1f}x   (the median SIL run)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "build/bench-sil")))
