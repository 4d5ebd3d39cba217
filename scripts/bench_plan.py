"""`make bench-plan`: plans made for every plant of the paper-uncertainty box from the nominal
robot file (not identified), at no headroom, run by the design centred on the box over the box's
first draws (SIL): the p95 of the mean path error, the p95 of the rose's time lost, and how many
diverged."""

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

from omnitrack.campaign import engine
from omnitrack.campaign.spec import load_campaign
from omnitrack.design.robot import load_robot
from omnitrack.errors import InputError
from omnitrack.hil.scenario import load_scenario
from omnitrack.planning import path_plan

ROBOT = "gains/paper_robot_tuned.toml"  # the nominal robot file, planned from
DESIGN = "gains/paper_robot_centred.toml"  # runs the plans: its model is the box's centre
HEADROOM = 0.0  # the time lost stays within the 40 s only with the whole supply planned
BOX = "hil/campaigns/paper-uncertainty.toml"
ROSE, CIRCLE = "hil/scenarios/rose-feasible-onpath.toml", "hil/scenarios/circle.toml"
WORKERS = 2


def main(out: Path, draws: int, headroom: float, design: str = DESIGN) -> int:
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    robot = load_robot(ROBOT)  # the nominal robot file, whatever design runs the plans
    plans = {}
    options = path_plan.Options(uncertainty=Path(BOX), headroom=headroom)
    for scenario in (ROSE, CIRCLE):
        sc = load_scenario(scenario)
        result = path_plan.plan(sc, robot, options)
        where = out / f"plan-{sc.name}"
        path_plan.write(result, where)
        plans[scenario] = where.resolve()
        print(
            f"plan of {sc.name} for every plant of the box: {result['duration_s']:.1f} s for a "
            f"{result['nominal_duration_s']:g} s path ({result['plants_planned_for']} plants, "
            f"headroom {headroom:g})"
        )
    box = Path(BOX).read_text()
    vary = box[box.index("[vary.") :]
    table = ", ".join(f'"{s}" = "{p}"' for s, p in plans.items())
    text = f"""[campaign]
name = "plan-uncertainty"
seed = 20261213
runs = {draws}
scenarios = ["{ROSE}", "{CIRCLE}"]
controllers = ["robust"]
plant = "changed"
link = "sil"
design = "{design}"
plans = {{ {table} }}

{vary}"""
    (out / "campaign.toml").write_text(text)
    campaign = load_campaign(out / "campaign.toml")
    outcome = engine.run(campaign, out / "runs", draws=draws, workers=WORKERS)
    rows = outcome.rows
    bad = [r for r in rows if r["status"] != "ok"]
    errors = np.array([r.get("m.mean_path_error_m") for r in rows], dtype=float)
    rose = np.array([r.get("m.time_lag_s") for r in rows if r["scenario"] == ROSE], dtype=float)
    diverged = sum(bool(r.get("m.diverged")) for r in rows)
    print(
        f"{campaign.name}: {draws} draws, {len(rows)} runs ({len(bad)} not ok), on plans of the box"
    )
    p95, worst = 1e3 * np.nanpercentile(errors, 95), 1e3 * np.nanmax(errors)
    print(f"  mean path error, p95     {p95:7.2f} mm   (max {worst:.2f} mm)")
    for scenario in (ROSE, CIRCLE):
        mine = np.array([r.get("m.mean_path_error_m") for r in rows if r["scenario"] == scenario])
        name = Path(scenario).stem
        print(f"    {name:22s} {1e3 * np.nanpercentile(mine, 95):7.2f} mm   (p95 of its runs)")
    w = max(rows, key=lambda r: r.get("m.mean_path_error_m") or 0.0)
    print(
        f"    the worst: {Path(w['scenario']).stem} draw {w['index']}, "
        f"{w['p.load_mass_kg']:.1f} kg at {w['p.armature_resistance_ohm']:.2f} ohm, "
        f"mean theta error {w.get('m.mean_abs_error.theta', float('nan')):.3f} rad, "
        f"saturated on {100 * (w.get('m.saturated_fraction') or 0.0):.0f} % of its steps"
    )
    print(f"  rose time lost, p95      {np.nanpercentile(rose, 95):7.1f} s")
    print(f"  diverged                 {diverged:7d}")
    for r in bad[:5]:
        print(f"  not ok: {r['scenario']} draw {r['index']}: {r.get('message')}")
    json.dump(
        {
            "p95_mean_path_error_m": float(np.nanpercentile(errors, 95)),
            "p95_rose_time_lost_s": float(np.nanpercentile(rose, 95)),
            "diverged": diverged,
            "not_ok": len(bad),
        },
        open(out / "bench-plan.json", "w"),
        indent=1,
    )
    return 0


def _arguments(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--draws", type=int, default=25)
    parser.add_argument("--headroom", type=float, default=HEADROOM)
    parser.add_argument(
        "--design",
        default=DESIGN,
        help="the design that runs the plans (they are made from the nominal robot file)",
    )
    args = parser.parse_args(argv)
    try:
        if args.draws < 1:
            raise ValueError(f"--draws: at least 1, got {args.draws}")
        path_plan.Options(headroom=args.headroom).check()
        load_robot(args.design)  # a robot file that loads and passes the design checks
    except (ValueError, InputError) as exc:
        parser.exit(2, f"error: {exc}\n")
    return args


if __name__ == "__main__":
    a = _arguments(sys.argv[1:])
    sys.exit(main(a.out, a.draws, a.headroom, a.design))
