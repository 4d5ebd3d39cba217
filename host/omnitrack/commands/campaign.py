"""`omnitrack campaign run|summary`: Monte-Carlo campaigns of bench runs on Dask."""

import argparse
import dataclasses
import math
import sys
from pathlib import Path

from omnitrack import builddir, input_files
from omnitrack.campaign import child, engine
from omnitrack.campaign.spec import Campaign, load_campaign
from omnitrack.commands.options import announce_build, count, workers
from omnitrack.errors import InputError, RunError
from omnitrack.hil import bench, target, transport
from omnitrack.messages import run_fields


def add_parser(subparsers):
    parser = subparsers.add_parser("campaign", help="Monte-Carlo campaigns of bench runs")
    sub = parser.add_subparsers(dest="campaign_command", required=True)
    run = sub.add_parser(
        "run", help="run a campaign file's runs (those not yet done in DIR) on Dask workers"
    )
    run.add_argument("campaign", help="campaign file (hil/campaigns/*.toml)")
    run.add_argument("--out", required=True, help="output directory (runs.parquet, summary.json)")
    run.add_argument(
        "--scheduler",
        metavar="tcp://HOST:8786",
        help="an existing Dask scheduler (default: a local cluster of one single-threaded "
        "worker process per core)",
    )
    run.add_argument(
        "--workers",
        type=workers,
        metavar="N",
        help="workers of the local cluster (default: cores)",
    )
    run.add_argument(
        "--runs", type=count, metavar="N", help="only the first N draws of the campaign"
    )
    run_fields.add_arguments(
        run, "the campaign file's, else each scenario's", run_fields.campaign_options()
    )
    run.add_argument(
        "--design",
        metavar="ROBOT.toml",
        help="run the firmware built with this robot file's gains, built first if missing or "
        "stale (default: the campaign file's design, else the build's own firmware)",
    )
    run.add_argument(
        "--keep-logs",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="keep every run's full log, DIR/runs/<id>/run.lcmlog (default: the campaign file's "
        "keep_logs, else not: a log not kept is written to memory, scored there and removed)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.set_defaults(func=run_campaign)
    summ = sub.add_parser("summary", help="print the table of a campaign's runs.parquet")
    summ.add_argument("dir", help="the campaign's output directory")
    summ.add_argument("--all", action="store_true", help="every metric, not the main ones")
    summ.add_argument(
        "--plots", action="store_true", help="also draw the figures again into DIR/plots"
    )
    summ.set_defaults(func=print_summary)


def _line(p: engine.Progress) -> str:
    c = p.counts
    return (
        f"{p.skipped + p.done}/{p.total} runs ({p.skipped} done before): {c['ok']} ok, "
        f"{c['failed']} failed, {c['timeout']} timed out, {c['error']} errors, {c['lost']} lost, "
        f"{p.retried} retried; {p.runs_per_min:.1f} runs/min"
    )


def run_campaign(args):
    if args.scheduler is not None and args.workers is not None:
        raise InputError("--workers is for the local cluster, not with --scheduler")
    campaign = load_campaign(args.campaign).with_design(args.design)
    given = run_fields.from_args(args)
    if given:
        campaign = dataclasses.replace(campaign, options={**campaign.options, **given})
    if args.keep_logs is not None:
        campaign = dataclasses.replace(campaign, keep_logs=args.keep_logs)
    check_built(campaign)
    tty = sys.stdout.isatty() and not args.quiet
    width = [0]

    def show(p: engine.Progress) -> None:
        if tty:
            text = _line(p)
            sys.stdout.write("\r" + text.ljust(width[0]))
            sys.stdout.flush()
            width[0] = len(text)

    try:
        outcome = engine.run(
            campaign,
            Path(args.out),
            draws=args.runs,
            scheduler=args.scheduler,
            workers=args.workers,
            on_progress=show,
            on_build=None if args.quiet else announce_build,
        )
    finally:
        if tty and width[0]:
            sys.stdout.write("\n")
    print(_line(outcome.progress))
    print(engine.render(outcome.summary))
    out = Path(args.out)
    print(f"wrote {out / 'runs.parquet'}, {out / 'summary.json'}", end="")
    print(f" and {len(outcome.plots)} plots in {out / 'plots'}" if outcome.plots else "")
    held = outcome.summary["pass"]
    for line in engine.verdict_lines(held):
        print(f"pass: {line}")
    if not held["held"]:
        short = [c for c, j in held["judged"].items() if not j["held"]]
        raise RunError(
            f"the campaign did not pass: too few {', '.join(short)} runs ok (see runs.parquet)"
        )
    return 0


def check_built(campaign: Campaign) -> None:
    """Refuses, before any worker starts, a campaign whose runs would each fail for want of the
    build's executables. A design's own build is the engine's to make, or to refuse."""
    if campaign.design is not None:
        return
    fields = child.link_fields(campaign.link)
    backend = transport.backend(fields["transport"])
    if not backend.in_process_target:
        target.create(fields["target"], variant=backend.firmware_variant).check()
    builddir.require_executable(bench.plant_executable(), "plant emulator")


# runs.parquet takes well under a kilobyte a run: a million runs fit in far less than this.
RUNS_TABLE_MAX_BYTES = 2**32


def print_summary(args):
    path = Path(args.dir) / "runs.parquet"
    if not path.exists():
        raise InputError(f"{path}: no such file (run the campaign first)")
    input_files.check_regular(path, "runs table", RUNS_TABLE_MAX_BYTES)
    rows = engine.read_parquet(path)
    stated = _stated(Path(args.dir))
    summary = engine.summarize(rows, _limits(stated))
    print(engine.render(summary, None if args.all else engine.SHOWN))
    must_pass = _must_pass(stated)
    if must_pass is not None:
        for line in engine.verdict_lines(engine.campaign_verdict(summary, must_pass)):
            print(f"pass: {line}")
    if args.plots:
        written = engine.write_plots(rows, Path(args.dir) / "plots")
        print(f"wrote {len(written)} plots in {Path(args.dir) / 'plots'}")
    return 0


def _stated(out: Path) -> tuple[Path, dict]:
    """What the campaign stated, its summary.json's `campaign` table ({} without one), with the
    file's path for the errors."""
    path = out / "summary.json"
    if not path.exists():
        return path, {}
    data = input_files.read_json(path, "campaign summary")
    stated = data.get("campaign") if isinstance(data, dict) else None
    return path, stated if isinstance(stated, dict) else {}


def _limits(stated: tuple[Path, dict]) -> dict:
    """The limits the campaign stated (none without a summary, or with one that states none)."""
    path, table = stated
    # a damaged summary would silently drop the limits from the table
    if "limits" not in table:
        return {}
    limits = table["limits"]
    if not isinstance(limits, dict) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        for v in limits.values()
    ):
        raise InputError(f"{path}: campaign.limits: not a table of finite numbers")
    return limits


def _must_pass(stated: tuple[Path, dict]) -> dict | None:
    """The campaign's [campaign.pass], as its summary.json keeps it (None without one)."""
    path, table = stated
    if "pass" not in table:
        return None
    must_pass = table["pass"]
    if not isinstance(must_pass, dict) or not all(
        isinstance(k, str)
        and isinstance(v, (int, float))
        and not isinstance(v, bool)
        and 0.0 < v <= 1.0
        for k, v in must_pass.items()
    ):
        raise InputError(f"{path}: campaign.pass: not a table of controller = fraction in (0, 1]")
    return must_pass
