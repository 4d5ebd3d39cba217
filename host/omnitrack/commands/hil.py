"""`omnitrack hil run|table5`: closed-loop runs of a target against the plant emulator."""

import argparse
import dataclasses
import sys
from pathlib import Path

from omnitrack.commands.options import announce_build, positive, workers
from omnitrack.commands.progress import ProgressDisplay
from omnitrack.commands.summary import summary
from omnitrack.design import ranges
from omnitrack.errors import InputError, RunError
from omnitrack.hil import bench, compiled, processes, table5, target, transport, variants
from omnitrack.hil.request import Request, Result
from omnitrack.hil.scenario import (
    CONTROLLERS,
    DURATION_MAX_S,
    SEED_MAX,
    check_overrides,
    load_scenario,
)
from omnitrack.messages import run_fields


def add_parser(subparsers):
    parser = subparsers.add_parser("hil", help="run scenarios with the firmware in the loop")
    sub = parser.add_subparsers(dest="hil_command", required=True)

    run = sub.add_parser("run", help="run one scenario and write DIR/metrics.json, tracking.png")
    run.add_argument("scenario", help="scenario file (hil/scenarios/*.toml)")
    run.add_argument("--controller", choices=CONTROLLERS, default="robust")
    run.add_argument(
        "--plant",
        help="true parameter set: primitive, changed, or one the "
        "scenario defines (default: the scenario's default_plant)",
    )
    run.add_argument("--out", required=True, help="output directory")
    run.add_argument(
        "--seed", type=_seed, help="seed of the measurement noise (default: the scenario's)"
    )
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        type=_override,
        metavar="KEY=VALUE",
        help="override one true plant parameter for this run, e.g. mass_kg=45 or "
        "coulomb_friction_n=0.1,0.1,0.2 (repeatable)",
    )
    run.add_argument(
        "--start-pose",
        type=_pose,
        metavar="X,Y,THETA",
        help="the robot's true start pose in m, m, rad (default: the scenario's)",
    )
    run_fields.add_arguments(run, "the scenario's, else the run interface's")
    run.add_argument(
        "--lcm-port",
        type=_port,
        metavar="PORT",
        help="UDP port of the run's LCM bus on the loopback group (default: a free one), "
        "for example to record it with lcm-logger as well",
    )
    _common(run)
    run.add_argument(
        "--bench",
        action="store_true",
        help="skip the plot and print the real-time factor (make bench-hil)",
    )
    run.set_defaults(func=run_one)

    t5 = sub.add_parser("table5", help="the paper's four Table 5 runs, measured beside the paper")
    t5.add_argument("--out", required=True, help="output directory")
    t5.add_argument(
        "--scenarios",
        type=Path,
        default=table5.SCENARIOS_DIR,
        metavar="DIR",
        help=f"folder of rose-paper.toml and astroid-paper.toml (default: {table5.SCENARIOS_DIR})",
    )
    t5.add_argument(
        "--jobs",
        type=workers,
        metavar="N",
        help="runs at a time, each pinned to a core of its own "
        "(default: one per core, at most four)",
    )
    _common(t5)
    t5.set_defaults(func=run_table5)


def _common(p):
    p.add_argument(
        "--duration",
        type=_duration,
        metavar="S",
        help=f"simulate only the first S seconds, at most {DURATION_MAX_S:g} "
        "(default: the scenario's duration)",
    )
    p.add_argument(
        "--target",
        choices=target.names(),
        default="posix",
        help="what runs the controller: the posix firmware, the tests' double-precision "
        "stand-in, the STM32F405 image in QEMU (qemu) or on a board (serial, with --can-channel) "
        "(default: posix)",
    )
    p.add_argument(
        "--firmware",
        metavar="EXE",
        type=Path,
        help="the target's executable, speaking the bench protocol, with its board.json "
        "beside it (default: the target's own, build/firmware/posix/omnitrack-fw for posix)",
    )
    p.add_argument(
        "--plan",
        metavar="DIR",
        type=Path,
        help="follow the timing plan of `omnitrack path plan --out DIR` (its plan.json): the "
        "path's clock runs at the plan's rates, and reactive time scaling, if on, only slows it",
    )
    p.add_argument(
        "--design",
        metavar="ROBOT.toml",
        help="run the firmware built with this robot file's gains, built first into "
        "build/variants/ if missing or stale (default: the build's own, gains/paper_robot.toml)",
    )
    p.add_argument(
        "--link",
        "--transport",
        dest="transport",
        choices=transport.names(links_processes=True),
        help="the bus between the plant and the target: lcm, or can (the firmware's CAN build "
        "over SLCAN or SocketCAN) (default: the scenario's link, else lcm)",
    )
    p.add_argument(
        "--can-interface",
        choices=("slcan", "socketcan"),
        help="with --link can: slcan (the firmware as an SLCAN device on 127.0.0.1, the default; "
        "with --target serial, the board's serial port) or socketcan",
    )
    p.add_argument(
        "--can-channel",
        help="with --can-interface socketcan: the interface, e.g. vcan0; with --target serial "
        "and slcan: the board's serial port, e.g. /dev/ttyUSB0 (or /dev/ttyACM0@921600)",
    )
    p.add_argument(
        "--telemetry-every",
        type=_steps,
        metavar="N",
        help="with --link can: the slow telemetry every N steps (default 10; 0: none)",
    )
    p.add_argument("--realtime", action="store_true", help="pace steps to the wall clock")
    p.add_argument(
        "--pace",
        type=_pace,
        metavar="N",
        default=0,
        help="pace steps at N times real time (default 0: as fast as lock-step goes)",
    )
    p.add_argument(
        "--timeout",
        type=_seconds(bench.LIMITS_S["timeout_s"]),
        metavar="S",
        help="wall-clock limit of a run",
    )
    p.add_argument(
        "--step-timeout",
        type=_seconds(bench.LIMITS_S["step_timeout_s"]),
        metavar="S",
        default=5.0,
        help="a step whose command takes longer is lost (default 5 s)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _seconds(most: float):
    """A type of a finite number of seconds in (0, most]."""

    def seconds(text):
        value = positive(text)
        if value > most:
            raise argparse.ArgumentTypeError(f"must be at most {most:g} s, got {text}")
        return value

    return seconds


_duration = _seconds(DURATION_MAX_S)


def _port(text):
    if not text.isdigit() or not 1024 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port number in 1024..65535, got {text!r}")
    return int(text)


def _seed(text):
    if not text.isdigit() or int(text) > SEED_MAX:
        raise argparse.ArgumentTypeError(f"must be an integer in 0..{SEED_MAX}, got {text!r}")
    return int(text)


def _steps(text):
    if not text.isdigit() or int(text) > 65535:
        raise argparse.ArgumentTypeError(f"must be a whole number of steps 0..65535, got {text!r}")
    return int(text)


def _pace(text):
    if not text.isdigit() or int(text) > 1000:
        raise argparse.ArgumentTypeError(f"must be a whole factor 0..1000, got {text!r}")
    return int(text)


def _pose(text):
    parts = text.split(",")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be three numbers X,Y,THETA, got {text!r}") from None
    try:
        return ranges.check_pose("X,Y,THETA", values)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _override(text):
    """KEY=VALUE, VALUE a number or a comma-separated list: a plant parameter within its range."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"must be KEY=VALUE, got {text!r}")
    try:
        numbers = [float(v) for v in value.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{key}: not a number or list of numbers: {value!r}"
        ) from None
    parsed = numbers[0] if len(numbers) == 1 else numbers
    try:
        check_overrides({key: parsed})
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return key, parsed


def _link_options(args, link: str) -> dict:
    """The transport's options from --can-*; refused for a link that takes none."""
    given = {
        "interface": args.can_interface,
        "channel": args.can_channel,
        "telemetry_every": args.telemetry_every,
    }
    given = {k: v for k, v in given.items() if v is not None}
    if given and link != "can":
        raise InputError(f"--can-* and --telemetry-every need --link can, not {link}")
    return given


def design_fields(design, target_name: str, link: str, scenarios, quiet: bool = False) -> dict:
    """The Request fields of a run with --design: the design's executables, built first if
    missing or stale, and its record; none without --design."""
    if design is None:
        return {}
    variant = variants.prepare(
        design, target_name, link, scenarios, on_build=None if quiet else announce_build
    )
    if variant.warning:
        print(f"warning: {variant.warning}", file=sys.stderr)
    return {
        "firmware": variant.firmware,
        "plant_executable": variant.plant,
        "design": variant.record,
    }


def firmware_fields(firmware, scenarios, quiet: bool = False) -> dict:
    """The Request fields of a run with --firmware built with another robot file's gains than
    the build's (as the hash it carries says): the plant of that design's build, built first if
    missing or stale, whose SIL firmware replays the run (logs/replay.py); none for a firmware
    of the build's own gains, or of no robot file beside the scenarios'."""
    if firmware is None or not scenarios:
        return {}
    carried = compiled.compiled_sha256(Path(firmware))
    if carried is None or carried == compiled.compiled_sha256(bench.plant_executable()):
        return {}
    robots = sorted({p for sc in scenarios for p in Path(sc.robot.path).parent.glob("*.toml")})
    robot = next((r for r in robots if compiled.file_sha256(r) == carried), None)
    if robot is None:
        return {}
    variant = variants.prepare(
        robot, "posix", "sil", scenarios, on_build=None if quiet else announce_build
    )
    return {"plant_executable": variant.plant}


def _shared(args, link: str = "lcm") -> dict:
    """The Request fields that `run` and `table5` take from the same options."""
    if args.design is not None and args.firmware is not None:
        raise InputError("--design builds the firmware it runs: not with --firmware")
    return {
        "duration_s": args.duration,
        "target": args.target,
        "firmware": args.firmware,
        "transport": link,
        "realtime": args.realtime,
        "pace": args.pace,
        "timeout_s": args.timeout,
        "step_timeout_s": args.step_timeout,
    }


def _raise_if_failed(result: Result) -> None:
    if not result.ok:
        raise RunError(result.message or "the run failed")


def run_one(args):
    scenario = load_scenario(args.scenario)
    if args.start_pose is not None:
        scenario = dataclasses.replace(scenario, start_pose=args.start_pose)
    overrides = dict(args.overrides)
    if len(overrides) != len(args.overrides):
        raise InputError("--set: a key is given twice")
    link = args.transport or target.lookup(args.target).default_transport or scenario.link
    options = _link_options(args, link)
    if args.lcm_port is not None:
        if link not in ("lcm", "can", "sil"):
            raise InputError(f"--lcm-port: the transport is {link}, which has no LCM bus")
        options["port"] = args.lcm_port
    shared = _shared(args, link)
    shared.update(design_fields(args.design, args.target, link, [scenario], args.quiet))
    shared.update(firmware_fields(args.firmware, [scenario], args.quiet))
    req = Request(
        scenario=scenario,
        controller=args.controller,
        plant=args.plant or scenario.default_plant,
        out_dir=Path(args.out),
        seed=args.seed,
        plant_overrides=overrides,
        transport_options=options,
        options=run_fields.from_args(args),
        plot=not args.bench,
        plan=args.plan,
        **shared,
    )
    display = ProgressDisplay(enabled=not args.quiet)
    try:
        # printed once the run's input is checked: bad input stays one line
        result = bench.run(req, on_progress=display.show, on_start=lambda: _print_need(req))
    finally:
        display.finish()
    if result.metrics is not None:
        print(summary(result.metrics, req.out_dir, plot=not args.bench))
    _raise_if_failed(result)
    if args.bench and result.metrics is not None:
        print(
            f"bench-hil: {result.metrics['simulated_s']:.1f} s simulated at "
            f"{result.metrics['link']['realtime_factor']:.1f}x real time"
        )
    return 0


def _print_need(req: Request) -> None:
    """The peak |u| the path's feedforward needs on the run's true plant, before the run; a
    warning where that passes the limit (no controller keeps the path's pace there)."""
    sc = req.scenario
    need = sc.need(req.plant, check_overrides(dict(req.plant_overrides)), req.duration_s)
    print(
        f"feasibility: the path's feedforward needs peak |u| {need.peak_abs_u:.3g} on plant "
        f"{req.plant} (wheel {need.wheel + 1}, t = {need.at_s:.1f} s); limit {sc.u_limit:g}",
        flush=True,
    )
    if need.peak_abs_u > sc.u_limit:
        print(
            f"warning: on plant {req.plant} the feedforward alone needs |u| "
            f"{need.peak_abs_u:.3g}, beyond the limit {sc.u_limit:g}: the run saturates "
            + (
                "and its time scaling slows the path"
                if req.run_options["time_scaling"]
                else "(--time-scaling slows the path to fit)"
            ),
            file=sys.stderr,
            flush=True,
        )


def run_table5(args):
    out = Path(args.out)
    link = args.transport or "lcm"
    shared = _shared(args, link)
    reqs = table5.requests(
        out, args.scenarios, transport_options=_link_options(args, link), **shared
    )
    if args.design is not None:
        fields = design_fields(
            args.design, args.target, link, [r.scenario for r in reqs], args.quiet
        )
        reqs = [dataclasses.replace(r, **fields) for r in reqs]
    fields = firmware_fields(args.firmware, [r.scenario for r in reqs], args.quiet)
    reqs = [dataclasses.replace(r, **fields) for r in reqs]
    jobs = args.jobs or min(len(reqs), len(processes.LOCKSTEP_CPUS.cpus))
    display = ProgressDisplay(enabled=not args.quiet)

    def finished(result: Result) -> None:
        display.finish(result.label)
        if not args.quiet and result.metrics is not None:
            print(summary(result.metrics, result.out_dir), flush=True)

    try:
        outcome = table5.run(reqs, out, jobs=jobs, on_progress=display.show, on_result=finished)
    finally:
        display.finish()
    if outcome.table is None:
        raise RunError(outcome.message or "a run of table 5 failed")
    if not args.quiet:
        print(table5.render(outcome.table))
        print(f"wrote {out / 'table5.md'} and {out / 'table5.json'}")
    return 0
