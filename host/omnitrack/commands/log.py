"""`omnitrack log info|metrics|plot|export|compare`: inspect the LCM logs of any run.

Every command reads the log once. A log that stops mid-event is read up to that point:
the command reports what it read, prints a warning with the byte offset, and exits 3.
"""

import json
import os
import sys

from omnitrack import input_files
from omnitrack.commands.options import finite
from omnitrack.errors import InputError

TRUNCATED_STATUS = 3


def add_parser(subparsers):
    parser = subparsers.add_parser(
        "log", help="inspect LCM logs recorded by the bench or lcm-logger"
    )
    sub = parser.add_subparsers(dest="log_command", required=True)

    p = sub.add_parser("info", help="channels, types, counts, rates, duration, sequence gaps")
    p.add_argument("log")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run_info)

    p = sub.add_parser("metrics", help="recompute the run's tracking metrics from the log alone")
    p.add_argument("log")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument(
        "--design",
        metavar="ROBOT.toml",
        help="the robot file the firmware was built with, for theorem1 and the replay (default: "
        "for theorem1, the one hil/scenarios/<the log's scenario>.toml names; for the replay, "
        "the build's gains)",
    )
    p.add_argument(
        "--no-replay",
        action="store_true",
        help="score the log's own telemetry, not the host build's replay of the run's inputs "
        "(a log of the double-precision stand-in)",
    )
    p.set_defaults(func=run_metrics)

    p = sub.add_parser("plot", help="path, errors and u against time")
    p.add_argument("log")
    p.add_argument("-o", "--output", required=True, help="FILE.png or FILE.svg")
    p.add_argument(
        "--channels", help="comma-separated channels to show (default: all telemetry and plant)"
    )
    p.add_argument("--t0", type=finite, help="start time, s")
    p.add_argument("--t1", type=finite, help="end time, s")
    p.set_defaults(func=run_plot)

    p = sub.add_parser("export", help="one table per channel, one column per field")
    p.add_argument("log")
    p.add_argument(
        "--format",
        choices=("csv", "parquet", "mcap"),
        default="csv",
        help="csv or parquet: one table per channel; mcap: one MCAP file for Foxglove and "
        "PlotJuggler (the log may be an LCM log, or a candump, ASC or BLF CAN log)",
    )
    p.add_argument(
        "-o", "--output", required=True, help="directory to write the tables into (mcap: FILE.mcap)"
    )
    p.set_defaults(func=run_export)

    p = sub.add_parser("compare", help="side-by-side metrics and overlaid paths of several runs")
    p.add_argument("logs", nargs="+")
    p.add_argument("-o", "--output", help="overlay plot, FILE.png or FILE.svg")
    p.add_argument("--labels", help="comma-separated labels, one per log")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_compare)


def _finish(events_list):
    """Prints the truncation warnings; returns the exit status."""
    status = 0
    for events in events_list:
        warning = events.warning()
        if warning:
            print(warning, file=sys.stderr)
            status = TRUNCATED_STATUS
    return status


def _progress():
    return sys.stderr.isatty()


def _warn(line) -> None:
    if line:
        print(line, file=sys.stderr)


def _check_logs(*paths):
    """Each log a regular file, or one error line at once: a FIFO would block the reader's open
    and a device stream without end. No size bound: a log is streamed. A missing one is left to
    the reader, which says so."""
    for path in paths:
        if os.path.lexists(path):
            input_files.check_regular(path, "log", None)


def run_info(args):
    from omnitrack.logs import can_log, info

    _check_logs(args.log)
    if can_log.is_can_log(args.log):
        result, can_events = can_log.info(args.log)
        print(json.dumps(result, indent=1) if args.json else can_log.format_info(result))
        return _can_status(can_events)
    channels, events = info.log_info(args.log, progress=_progress())
    result = info.as_dict(channels, events)
    print(json.dumps(result, indent=1) if args.json else info.format_text(result))
    _warn(info.malformed_warning(result))
    return _finish([events])


def _can_status(can_events) -> int:
    """Prints a CAN log's warnings; returns the exit status."""
    for line in can_events.warnings():
        _warn(line)
    return TRUNCATED_STATUS if can_events.damage else 0


def _built_variant(sha: str):
    """The build tree of build/variants/ whose plant carries the gains of robot file `sha` (a
    run with --design of a robot file outside gains/ made it), or None."""
    from omnitrack import builddir
    from omnitrack.hil import compiled, target, variants

    for vdir in sorted(builddir.path(variants.VARIANTS_DIR).glob(f"*-{sha[:12]}")):
        plant = target.plant_executable(vdir)
        if plant.is_file() and compiled.compiled_sha256(plant) == sha:
            return vdir
    return None


def _replay(design_path=None):
    """The command that replays a log's run by the build whose gains its firmware carried: a
    function of the log's bench_info_t (logs/replay.py). Given a robot file, by its design's;
    else, where the log names a robot file of gains/ other than the build's, by that one's."""
    from omnitrack import project
    from omnitrack.hil import compiled, target

    def tree(robot_file, sha=None):
        """The build tree of the design's gains: the one a run made, else made now."""
        from omnitrack.hil import variants  # the design's modules: only for a design's log

        if sha is not None:
            made = variants.locate(str(robot_file), sha, "posix", "sil")
            if made.plant is not None and made.plant.is_file():
                return made.directory  # a run of the design built it: nothing to design again
        return variants.prepare(robot_file, "posix", "sil").directory

    chosen = tree(design_path) if design_path is not None else None

    def argv_of(info):
        root = chosen
        sha = info.robot_sha256
        built = compiled.compiled_sha256(target.plant_executable())  # None: no build here
        if root is None and sha and built is not None and sha != built:
            robots = sorted(project.path("gains").glob("*.toml"))
            robot = next((r for r in robots if compiled.file_sha256(r) == sha), None)
            if robot is not None:
                root = tree(robot, sha)
            else:
                root = _built_variant(sha)  # the run's own design's build (a robot file elsewhere)
            if root is None:
                raise InputError(
                    f"the log's firmware carries the gains of robot file {sha}, which no robot "
                    f"file of gains/ has and no build of build/variants/ carries: give it with "
                    f"--design ROBOT.toml"
                )
        return target.replay_of(info, root)

    return argv_of


def _metrics(path, design=None, replay=None, started=None):
    from omnitrack.hil.scenario import design_of
    from omnitrack.logs.metrics import compute_metrics

    logs: list = []
    result = compute_metrics(
        path,
        on_log=logs.append,
        design=design,
        design_of=design_of,
        replay=replay,
        started=started,
    )
    _warn(logs[0].malformed.warning())
    return result, logs[0].events


def run_metrics(args):
    _check_logs(args.log)
    replay = None if args.no_replay else _replay(args.design)
    # The replay starts before the scoring's modules load: it takes longest.
    from omnitrack.logs.replay_process import Replay

    started = Replay.for_log(args.log, replay) if replay is not None else None
    try:
        from omnitrack.design.robot import load_robot

        design = load_robot(args.design) if args.design else None
    except BaseException:
        if started is not None:
            started.stop()
        raise
    result, events = _metrics(args.log, design, replay, started)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        width = max(len(k) for k in result)
        for key, value in result.items():
            print(f"{key:<{width}}  {_show(value)}")
    return _finish([events])


def _show(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    return str(value)


def _channels(arg):
    return None if not arg else {c.strip() for c in arg.split(",") if c.strip()}


def run_plot(args):
    from omnitrack.logs import plot, series

    _check_logs(args.log)
    plot.check_output(args.output)
    data, events = series.collect(
        args.log, _channels(args.channels), args.t0, args.t1, _progress(), warn=_warn
    )
    if args.channels:
        missing = _channels(args.channels) - set(data)
        if missing:
            raise InputError(
                f"{args.log}: no telemetry or plant channel named {', '.join(sorted(missing))}"
            )
    fig = plot.tracking_figure(data, os.path.basename(args.log))
    plot.save(fig, args.output)
    print(f"wrote {args.output}")
    return _finish([events])


def run_export(args):
    from omnitrack.logs import export

    _check_logs(args.log)
    if args.format == "mcap":
        from omnitrack.logs.mcap_export import export_mcap

        counts, damaged = export_mcap(args.log, args.output, _progress(), warn=_warn)
        print(f"{sum(counts.values())} messages on {len(counts)} topics -> {args.output}")
        return TRUNCATED_STATUS if damaged else 0
    from omnitrack.logs import can_log

    if can_log.is_can_log(args.log):
        tables, can_events = export.export_can(args.log, args.format, args.output)
        for channel, (path, rows) in tables.items():
            print(f"{channel}: {rows} rows -> {path}")
        return _can_status(can_events)
    tables, events = export.export(args.log, args.format, args.output, _progress(), warn=_warn)
    for channel, (path, rows) in tables.items():
        print(f"{channel}: {rows} rows -> {path}")
    return _finish([events])


COMPARE_KEYS = (
    "mean_abs_error",
    "max_abs_error",
    "energy_uRu",
    "energy_electrical_J",
    "saturated_fraction",
    "peak_abs_u",
    "steps",
)


def _default_labels(paths):
    """File names, or parent/name where two logs share a name (each bench run writes run.lcmlog)."""
    names = [os.path.basename(p) for p in paths]
    if len(set(names)) == len(names):
        return names
    return [
        os.path.join(os.path.basename(os.path.dirname(os.path.abspath(p))), n)
        for p, n in zip(paths, names)
    ]


def run_compare(args):
    from omnitrack.logs import plot, series

    _check_logs(*args.logs)
    labels = args.labels.split(",") if args.labels else _default_labels(args.logs)
    if len(labels) != len(args.logs):
        raise InputError(f"--labels has {len(labels)} labels for {len(args.logs)} logs")
    if args.output:
        plot.check_output(args.output)
    results, all_events, runs = [], [], []
    for path, label in zip(args.logs, labels):
        m, events = _metrics(path, replay=_replay())
        results.append(m)
        all_events.append(events)
        if args.output:
            data, _ = series.collect(path)
            runs.append((label, data))
    if args.json:
        print(json.dumps(dict(zip(labels, results)), indent=1))
    else:
        keys = [k for k in COMPARE_KEYS if any(k in r for r in results)]
        cells = [[_show(r.get(k, "-")) for r in results] for k in keys]
        width = max(len(k) for k in keys) + 2
        col = max(len(c) for c in [*labels, *(c for row in cells for c in row)]) + 3
        print(" " * width + "".join(f"{lb:>{col}}" for lb in labels))
        for k, row in zip(keys, cells):
            print(f"{k:<{width}}" + "".join(f"{c:>{col}}" for c in row))
    if args.output:
        plot.save(plot.overlay_figure(runs, " vs ".join(labels)), args.output)
        print(f"wrote {args.output}")
    return _finish(all_events)
