"""`make bench-can`: rose-paper over CAN (SLCAN on 127.0.0.1) beside the same run over LCM, in one
run of this script: the real-time factor of each, the frames per second on the CAN link, and
the worst-case bus load from the DBC."""

import sys
from pathlib import Path

from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.messages import busload


def _rtf(result) -> float:
    return result.metrics["link"]["realtime_factor"]


def main(out: Path) -> int:
    scenario = load_scenario(Path("hil/scenarios/rose-paper.toml"))
    results = {}
    for link in ("lcm", "can"):
        req = Request(
            scenario=scenario,
            controller="robust",
            plant="changed",
            out_dir=out / link,
            transport=link,
            plot=False,
        )
        r = bench.run(req)
        if r.metrics is None:
            print(f"error: the {link} run failed: {r.message}", file=sys.stderr)
            return 1
        results[link] = r
    frames = sum(1 for _ in open(out / "can" / "run.can.log"))
    wall = results["can"].timing["plant_loop_wall_s"]
    print(f"rose-paper, robust, changed plant, {results['can'].metrics['steps']} steps at 1 kHz:")
    for link, r in results.items():
        print(
            f"  {link:<4} real-time factor {_rtf(r):6.1f}x   "
            f"(wall {r.timing['plant_loop_wall_s']:.2f} s)"
        )
    print(f"  can/lcm ratio {_rtf(results['can']) / _rtf(results['lcm']):.2f}")
    print(f"  CAN frames on the link: {frames}, {frames / wall:,.0f} frames/s")
    print(
        f"  worst-case bus load at 1 Mbit/s (DBC, slow telemetry every 10 steps): "
        f"{100 * busload.total_fraction():.1f} %"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "build/bench-can")))
