"""`omnitrack identify RUN --robot ROBOT.toml -o identified.toml`: the loaded robot estimated from
one run's log (the commands and the encoder counts), by least squares on Eq. (10)."""

from pathlib import Path

RUN_LOG = "run.lcmlog"


def add_parser(subparsers):
    p = subparsers.add_parser(
        "identify",
        help="estimate the load, the armature resistance and the friction from a run's log",
    )
    p.add_argument("run", help="a bench run's folder (its run.lcmlog) or an LCM log")
    p.add_argument(
        "--robot", required=True, metavar="ROBOT.toml", help="the robot file to start from"
    )
    p.add_argument(
        "-o", "--output", required=True, metavar="OUT.toml",
        help="the robot file with the estimates in place; OUT.json beside it holds the report",
    )  # fmt: skip
    p.set_defaults(func=run_identify)


def run_identify(args):
    from omnitrack.atomic_files import write_json_atomic, write_text_atomic
    from omnitrack.design.robot import load_robot
    from omnitrack.errors import InputError
    from omnitrack.planning import identify

    robot = load_robot(args.robot)
    log = Path(args.run)
    if log.is_dir():
        log = log / RUN_LOG
    out = Path(args.output)
    if out.suffix != ".toml":
        raise InputError(f"{out}: the output is a robot file: it must end in .toml")
    report = identify.fit(identify.motion_of(log, robot), robot)
    name = out.stem
    text = identify.robot_text(Path(args.robot), report["estimates"], name)
    report.update(log=str(log), robot_file=str(args.robot), identified=str(out))
    report["not_identified"] = {
        "back_emf_v_s_per_rad": "kept from the robot file: it and the viscous friction act only "
        "through one sum on the wheel speed (R_a F_v / k_t + k_e), which the fit finds; the "
        "viscous friction is that sum less the robot file's k_e"
    }
    header = (
        f"# {name}: {args.robot} with the load, the armature resistance and the viscous "
        f"friction identified by "
        f"`omnitrack identify` from {log}\n# (report: {out.with_suffix('.json').name})\n"
    )
    write_text_atomic(out, header + text)
    write_json_atomic(out.with_suffix(".json"), report)
    load_robot(out)  # what was written is a robot file the tools take
    est, sd = report["estimates"], report["standard_errors"]
    for key in identify.NAMES:
        if key not in sd:
            print(f"  {key:30s} {est[key]} (the robot file's)")
        elif isinstance(est[key], list):
            pairs = ", ".join(f"{e:.4g} ± {s:.2g}" for e, s in zip(est[key], sd[key], strict=True))
            print(f"  {key:30s} {pairs}")
        else:
            print(f"  {key:30s} {est[key]:.5g} ± {sd[key]:.2g}")
    print(f"  fit: {report['samples']} steps, rms residual {report['rms_residual_u']:.4f} in u")
    print(f"  {out}, {out.with_suffix('.json')}")
    return 0
