"""`omnitrack path plan`: the timing of a scenario's path, as fast as the supply allows for a
robot model (or for every plant of an uncertainty box), with the true plant's bound beside it."""

import argparse
from pathlib import Path

from omnitrack.commands.options import count, finite


def add_parser(subparsers):
    parser = subparsers.add_parser("path", help="plan the timing of a scenario's path")
    sub = parser.add_subparsers(dest="path_command", required=True)
    p = sub.add_parser(
        "plan",
        help="the minimum-time clock rate along the path under the voltage limit "
        "(plan.json, plan.png, the firmware's timing table)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("scenario", help="hil/scenarios/NAME.toml")
    p.add_argument(
        "--robot",
        metavar="ROBOT.toml",
        help="the model planned for (default: the scenario's robot file)",
    )
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument(
        "--objective",
        default="time",
        choices=("time", "energy"),
        help="the minimum duration, or the least electrical energy for --duration",
    )
    p.add_argument(
        "--duration", type=finite, metavar="T", help="--objective energy: the run's duration, s"
    )
    p.add_argument(
        "--front",
        action="store_true",
        help="also the least energy at 1, 1.25, ... 2 times the minimum time (front.png)",
    )
    p.add_argument(
        "--headroom",
        type=finite,
        default=0.05,
        help="share of the input limit left to the feedback",
    )
    p.add_argument(
        "--rate-max",
        type=finite,
        default=1.0,
        help="the fastest clock rate, times the nominal path",
    )
    p.add_argument(
        "--ends",
        default="rest",
        choices=("rest", "free"),
        help="the clock at rest at both ends, or free",
    )
    p.add_argument(
        "--uncertainty",
        metavar="BOX.toml",
        help="plan for every plant of a campaign file's [vary] box",
    )
    p.add_argument(
        "--plant", help="the scenario's plant set for the true bound (default: its default plant)"
    )
    p.add_argument(
        "--knots",
        type=count,
        default=1024,
        help="the timing table's knots, at most (2..1024; fewer travel faster over CAN)",
    )
    p.add_argument(
        "--model-is-plant",
        action="store_true",
        help="plan on the true plant set's parameters (--plant), not the robot file's: a reference",
    )
    p.add_argument(
        "--grid", type=count, default=16000, help="grid points along the path (100..200000)"
    )
    p.set_defaults(func=run_plan)


def run_plan(args):
    from omnitrack.design.robot import load_robot
    from omnitrack.hil.scenario import load_scenario
    from omnitrack.planning import path_plan

    sc = load_scenario(args.scenario)
    robot = load_robot(args.robot) if args.robot else sc.robot
    if args.plant is not None:
        sc.check_plant(args.plant)
    opt = path_plan.Options(
        objective=args.objective,
        headroom=args.headroom,
        rate_max=args.rate_max,
        ends=args.ends,
        grid_points=args.grid,
        uncertainty=None if args.uncertainty is None else Path(args.uncertainty),
        plant=args.plant,
        model_is_plant=args.model_is_plant,
        duration_s=args.duration,
        front=args.front,
        knots=args.knots,
    )
    result = path_plan.plan(sc, robot, opt)
    path_plan.write(result, Path(args.out))
    bound, r = result["true_plant_bound"], result
    print(
        f"{sc.name}: {r['duration_s']:.2f} s for a {r['nominal_duration_s']:g} s path "
        f"(+{r['time_lost_s']:.2f} s) at |u| <= {r['u_max']:g}, rate <= {r['rate_max']:g}; "
        f"the input limits {100 * r['limit_binds']['input_fraction']:.0f} % of it; on plant "
        f"{bound['plant']} at |u| <= {bound['u_max']:g} the bound is {bound['duration_s']:.2f} s"
    )
    print(f"  {Path(args.out) / 'plan.json'}, {Path(args.out) / 'plan.png'}")
    return 0
