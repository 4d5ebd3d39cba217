"""`omnitrack hil run|table5`: closed-loop runs of the firmware against the plant emulator."""

from pathlib import Path

from omnitrack.hil import bench
from omnitrack.hil.scenario import CONTROLLERS, load_scenario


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
    _common(t5)
    t5.set_defaults(func=run_table5)


def _common(p):
    p.add_argument(
        "--duration",
        type=_positive,
        metavar="S",
        help="simulate only the first S seconds (default: the scenario's duration)",
    )
    p.add_argument(
        "--firmware",
        metavar="EXE",
        help="firmware executable speaking the bench protocol "
        "(default: build/firmware/posix/omnitrack-fw)",
    )
    p.add_argument("--realtime", action="store_true", help="pace steps to the wall clock")
    p.add_argument("--timeout", type=_positive, metavar="S", help="wall-clock limit of a run")
    p.add_argument(
        "--step-timeout",
        type=_positive,
        metavar="S",
        default=5.0,
        help="a step whose command takes longer is lost (default 5 s)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _positive(text):
    import argparse

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _port(text):
    import argparse

    if not text.isdigit() or not 1024 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port number in 1024..65535, got {text!r}")
    return int(text)


def _seed(text):
    import argparse

    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return int(text)


def run_one(args):
    scenario = load_scenario(args.scenario)
    if args.seed is not None:
        scenario.seed = args.seed
    req = bench.Request(
        scenario=scenario,
        controller=args.controller,
        plant=args.plant or scenario.default_plant,
        out_dir=Path(args.out),
        duration_s=args.duration,
        firmware=args.firmware,
        realtime=args.realtime,
        quiet=args.quiet,
        timeout_s=args.timeout,
        step_timeout_s=args.step_timeout,
        plot=not args.bench,
        lcm_port=args.lcm_port,
    )
    result = bench.run(req)
    print(bench.summary(result, Path(args.out), plot=not args.bench))
    if args.bench:
        print(
            f"bench-hil: {result['simulated_s']:.1f} s simulated at "
            f"{result['realtime_factor']:.1f}x real time"
        )
    return 0 if result["ok"] else 1


def run_table5(args):
    from omnitrack.hil import table5

    table5.run(
        Path(args.out),
        duration_s=args.duration,
        firmware=args.firmware,
        realtime=args.realtime,
        quiet=args.quiet,
        timeout_s=args.timeout,
        step_timeout_s=args.step_timeout,
    )
    return 0
