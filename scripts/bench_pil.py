"""`make bench-pil`: the first 30 s of rose-feasible in QEMU (the STM32F405 PIL image, -icount shift 0) beside the
same run of the posix CAN build on the same PWM period, in one run of this script: the
instructions per control step on the Cortex-M4, split into its stages (mean, 99th percentile,
maximum) with their share of the 1 ms period at 168 MHz, the stack's high-water mark beside the
static worst case from `make size`, the PIL real-time factor, and whether the two runs' bridge
commands are equal, command for command."""

import json
import subprocess
import sys
from pathlib import Path

import compare_runs

from omnitrack import builddir
from omnitrack.hil import bench, mcu_target
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario

SCENARIO = Path("hil/scenarios/rose-feasible.toml")
DURATION_S = 30.0  # of its 279.6 s: the PIL runs at about half real time
STAGES = ("odometry", "trajectory", "law", "output", "step")
BUDGET = 168_000  # instructions in 1 ms at 168 MHz, at one per cycle
HARD = 0.10  # the hard budget: 10 % of the period
TARGET = 3000  # instructions per step


def static_stack() -> int | None:
    elf = mcu_target.pil_image()
    out = subprocess.run(
        [
            sys.executable,
            "firmware/boards/stm32f405/image_size.py",
            str(elf),
            "--obj",
            str(elf.parent / "obj"),
            "--flash-budget",
            "1048576",
            "--ram-budget",
            "196608",
            "--stack-budget",
            "8192",
            "--json",
            str(elf.parent / "size.json"),
        ],
        capture_output=True,
        text=True,
    )
    if out.returncode != 0:
        return None
    return json.loads((elf.parent / "size.json").read_text())["stack"]


def main(out: Path) -> int:
    scenario = load_scenario(SCENARIO)
    same_pwm = builddir.path("firmware", "posix-can-stm32f405-pwm", "omnitrack-fw")
    runs = {}
    for name, target, exe in (("posix", "posix", same_pwm), ("qemu", "qemu", None)):
        req = Request(
            scenario=scenario,
            controller="robust",
            plant=scenario.default_plant,
            out_dir=out / name,
            target=target,
            firmware=exe,
            transport="can",
            duration_s=DURATION_S,
            plot=False,
        )
        r = bench.run(req)
        if not r.ok:
            print(f"error: the {name} run failed: {r.message}", file=sys.stderr)
            return 1
        runs[name] = r
    pil = runs["qemu"].timing["pil"]
    ins = pil["instructions"]
    steps = runs["qemu"].metrics["steps"]
    print(
        f"{SCENARIO.stem}, robust, {steps} steps at 1 kHz; Cortex-M4 instructions per control "
        f"step under QEMU -icount shift 0 ({ins['steps']} steps profiled, a mark's own "
        f"{ins['mark_overhead']} subtracted; p99 to {ins['bin_width']} instructions):"
    )
    print(
        f"  {'stage':<11} {'mean':>8} {'p99':>7} {'max':>7}   share of 1 ms at 168 MHz (mean/max)"
    )
    for k in STAGES:
        s = ins[k]
        print(
            f"  {k:<11} {s['mean']:8.0f} {s['p99']:7d} {s['max']:7d}   "
            f"{100 * s['mean'] / BUDGET:5.2f} % / {100 * s['max'] / BUDGET:5.2f} %"
        )
    core = sum(ins[k]["mean"] for k in ("odometry", "trajectory", "law"))
    print(f"  odometry + trajectory + law (the step less its output stage): mean {core:.0f}")
    worst = ins["step"]["max"]
    print(
        f"  hard budget {HARD:.0%} of the period ({BUDGET * HARD:,.0f}): "
        f"{'met' if worst <= BUDGET * HARD else 'EXCEEDED'}; target {TARGET} per step: "
        f"{'met' if ins['step']['mean'] <= TARGET else 'not met'} (mean {ins['step']['mean']:.0f})"
    )
    stack = static_stack()
    print(
        f"  stack: high-water mark {pil['stack_high_water_bytes']} B painted, static worst case "
        f"{stack if stack is not None else '?'} B, of {pil['stack_reserved_bytes']} B reserved"
    )
    rq, rp = (
        runs["qemu"].metrics["link"]["realtime_factor"],
        runs["posix"].metrics["link"]["realtime_factor"],
    )
    print(
        f"  real-time factor: PIL (QEMU) {rq:.1f}x, posix CAN build {rp:.1f}x (ratio {rq / rp:.2f})"
    )
    same = compare_runs.compare(runs["posix"].out_dir, runs["qemu"].out_dir)
    print(
        "  bridge commands: "
        + (
            "equal to the posix build's, command for command"
            if not same
            else "DIFFER: " + "; ".join(same)
        )
    )
    return 0 if not same else 1


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "build/bench-pil")))
