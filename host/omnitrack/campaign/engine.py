"""Runs a campaign on Dask's distributed scheduler and writes DIR/runs.parquet and
DIR/summary.json.

Each run goes to a worker as one task (omnitrack.campaign.task), in its own process group with
its own LCM port and channel prefix. Each try of a run writes into a directory of its own,
DIR/runs/.attempts/ID.N.HEX; the client, once it has the try's outcome, writes record.json into
it and renames it to DIR/runs/ID in one step. DIR/runs/ID/record.json marks the run done: a
campaign run again over the same DIR runs only the runs without one, and what a lost try still
writes stays in its own directory. A task that raises is the worker's fault, not the run's (a
worker lost, a connection cut): it is sent again up to the campaign's `retries`, counted as
`lost` in its row, apart from the runs that failed their checks.
"""

import concurrent.futures
import dataclasses
import logging
import math
import os
import secrets
import shlex
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from omnitrack import builddir
from omnitrack.atomic_files import atomic_outputs, make_dir, write_json_atomic
from omnitrack.campaign import records, task
from omnitrack.campaign.spec import Campaign, RunSpec
from omnitrack.errors import InputError, RunError
from omnitrack.logs import metric_registry, verdict
from omnitrack.messages import run_fields

STATUSES = records.STATUSES
PERCENTILES = (50, 95, 99)
AXES = metric_registry.AXES
COUNTED = tuple(m for m in metric_registry.METRICS if m.campaign == "count")


@dataclasses.dataclass
class Progress:
    total: int  # the runs asked for
    skipped: int  # done in an earlier call
    done: int = 0  # ended in this call
    counts: dict = dataclasses.field(default_factory=lambda: dict.fromkeys(STATUSES, 0))
    retried: int = 0  # tasks sent again after a lost worker
    started: float = dataclasses.field(default_factory=time.monotonic)

    @property
    def runs_per_min(self) -> float:
        wall = time.monotonic() - self.started
        return 60.0 * self.done / wall if wall > 0 else 0.0


@dataclasses.dataclass(frozen=True)
class Outcome:
    progress: Progress
    rows: list
    summary: dict
    plots: list  # the figures written


ATTEMPTS = ".attempts"


def run_dir(out: Path, run: RunSpec) -> Path:
    return Path(out) / "runs" / run.run_id


def record_path(out: Path, run: RunSpec) -> Path:
    return run_dir(out, run) / "record.json"


def attempt_dir(out: Path, run: RunSpec, tries) -> Path:
    # random as well as numbered: a campaign run again over DIR counts its tries from 0 again
    return Path(out) / "runs" / ATTEMPTS / f"{run.run_id}.{tries}.{secrets.token_hex(4)}"


def _commit(out: Path, run: RunSpec, attempt: Path | None, record: dict) -> dict:
    """Makes the try's directory the run's, record.json in it, with one rename: the run is done
    at once and whole. A run lost to workers gets a new directory, its last try may still write;
    so does a try whose directory the client does not see (workers on another file system)."""
    if attempt is None or not attempt.is_dir():
        attempt = attempt_dir(out, run, "record")
        make_dir(attempt)
    write_json_atomic(attempt / "record.json", record)
    final = run_dir(out, run)
    try:
        os.rename(attempt, final)
    except OSError:
        if record_path(out, run).exists():
            # done first by another campaign over the same DIR: that one stands
            return records.read_record(record_path(out, run), run)
        # a run directory never committed (an older layout's try): kept aside, as a lost try
        os.rename(final, attempt_dir(out, run, "stale"))
        os.rename(attempt, final)
    return record


def _simulated(run: RunSpec, scenario_duration: float) -> float:
    return run.duration_s if run.duration_s is not None else scenario_duration


def _timeout(campaign: Campaign, run: RunSpec, scenario_duration: float) -> float:
    if campaign.timeout_s is not None:
        return campaign.timeout_s
    # above the bench's own limit: it fails first, with a cause
    return 90.0 + 3.0 * _simulated(run, scenario_duration)


def _client(scheduler: str | None, workers: int | None):
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="15s"), None
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    n = workers or len(os.sched_getaffinity(0))
    # A worker lost mid-run comes back to the client at once, to be counted and sent again.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        # Everything on the loopback; the scheduler's HTTP server (health, metrics) starts
        # whatever the dashboard setting, so it takes a free port rather than 8787.
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            worker_dashboard_address=None,
            silence_logs=50,
        )
    return Client(cluster), cluster


def run(
    campaign: Campaign,
    out,
    *,
    draws: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    on_progress: Callable[[Progress], None] | None = None,
    plots: bool = True,
    on_build: Callable | None = None,
) -> Outcome:
    """`on_build(variant)` is called before the campaign's design (if any) is built."""
    from dask.distributed import as_completed

    out = Path(out).absolute()
    make_dir(out / "runs")
    runs = campaign.expand(draws)
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        raise InputError(f"{campaign.path}: two runs have the same parameters")
    # the runs done before, each record checked to be its run's before any worker starts
    done = {
        r.run_id: records.read_record(record_path(out, r), r)
        for r in runs
        if os.path.lexists(record_path(out, r))
    }
    todo = [r for r in runs if r.run_id not in done]
    progress = Progress(total=len(runs), skipped=len(runs) - len(todo))
    durations = {}
    if todo:
        from omnitrack.hil.scenario import load_scenario

        loaded = [load_scenario(s) for s in campaign.scenarios]
        durations = {s: sc.duration_s for s, sc in zip(campaign.scenarios, loaded)}
        if campaign.design is not None:
            _build_design(campaign, todo[0], loaded, on_build)
    env = {builddir.ENV_VAR: str(builddir.build_dir().absolute())}
    cwd = str(Path.cwd())
    client = cluster = None
    try:
        if todo:
            client, cluster = _client(scheduler, workers)
            lost = dict.fromkeys((r.run_id for r in todo), 0)
            by_key: dict = {}

            def submit(r: RunSpec):
                attempt = attempt_dir(out, r, lost[r.run_id])
                spec = {
                    **r.params(),
                    "index": r.index,
                    "run_id": r.run_id,
                    "keep_log": campaign.keep_logs,
                }
                fut = send(
                    client,
                    f"run-{r.run_id}-{lost[r.run_id]}",
                    (spec, str(attempt), cwd, env, _timeout(campaign, r, durations[r.scenario])),
                    # longest first: the last runs to end are short ones, so that no worker
                    # idles long while another finishes a long run
                    round(1000 * _simulated(r, durations[r.scenario])),
                )
                by_key[fut.key] = (r, attempt)
                return fut

            where = scheduler or "of the local cluster"
            pending = as_completed([submit(r) for r in todo])
            for fut in _ended(client, pending, where):
                r, attempt = by_key.pop(fut.key)
                try:
                    outcome = fut.result()
                except Exception as exc:  # noqa: BLE001 - the worker's, whatever it is
                    if _scheduler_lost(client, exc):
                        raise _lost_scheduler(where) from None
                    lost[r.run_id] += 1
                    if lost[r.run_id] <= campaign.retries:
                        progress.retried += 1
                        pending.add(submit(r))
                        continue
                    outcome = {
                        "status": "lost",
                        "message": f"no worker finished it in {lost[r.run_id]} tries: "
                        f"{type(exc).__name__}: {exc}".splitlines()[0],
                        "metrics": None,
                    }
                    attempt = None
                record = {
                    **r.params(),
                    "index": r.index,
                    "run_id": r.run_id,
                    "lost": lost[r.run_id],
                    **outcome,
                }
                done[r.run_id] = _commit(out, r, attempt, record)
                progress.done += 1
                progress.counts[outcome["status"]] = progress.counts.get(outcome["status"], 0) + 1
                if on_progress is not None:
                    on_progress(progress)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        rows = [_row(done[r.run_id]) for r in runs if r.run_id in done]
        summary = summarize(rows, campaign.limits)
        summary["pass"] = campaign_verdict(summary, campaign.must_pass)
        summary["campaign"] = {
            "name": campaign.name,
            "file": str(campaign.path),
            "runs": len(runs),
            "limits": campaign.limits,
            "pass": campaign.must_pass,
            "design": campaign.design,
            "design_sha256": runs[0].design_sha256 if runs else None,
            "plans": {s: str(p.path) for s, p in campaign.plans.items()},
        }
        write_parquet(out / "runs.parquet", rows)
        write_json_atomic(out / "summary.json", _finite(summary))
    return Outcome(progress, rows, summary, write_plots(rows, out / "plots") if plots else [])


def send(client, key: str, args: tuple, priority: int):
    """Submits one try of a run. What cannot be sent fails the campaign at once, in one line:
    the client serialises a task's arguments as it submits it, but the scheduler packs its
    priority later with msgpack, whose failure (an integer beyond 64 bits) Dask only logs,
    leaving the task pending for ever; both are tried here first."""
    from distributed.protocol import dumps

    # Dask logs its failure with a traceback: the campaign's one line says it instead
    log = logging.getLogger("distributed.protocol.core")
    disabled, log.disabled = log.disabled, True
    try:
        # the scheduler orders by -priority: both must pack
        dumps({"priority": (priority, -priority), "args": list(args)})
        return client.submit(task.execute, *args, key=key, pure=False, retries=0, priority=priority)
    except Exception as exc:  # noqa: BLE001 - whatever the serialisers raise
        if getattr(client, "status", "running") != "running":
            raise  # a client without its scheduler: not the task's doing
        raise RunError(
            f"cannot send {key} to the workers: {type(exc).__name__}: {exc}".splitlines()[0]
        ) from None
    finally:
        log.disabled = disabled


def _lost_scheduler(where: str) -> RunError:
    return RunError(
        f"lost the Dask scheduler {where}: run the campaign again for the runs not done yet"
    )


def _scheduler_lost(client, exc: Exception) -> bool:
    """A client that loses its scheduler cancels every future: not a worker's fault, and not
    one to retry (what the scheduler knew of the runs is gone), so not counted as a lost try."""
    return client.status != "running" or isinstance(exc, concurrent.futures.CancelledError)


def _ended(client, pending, where: str):
    """The futures of `pending` as they end. A client that lost its scheduler for good closes
    and leaves any future it still had pending for ever: the campaign then ends."""
    while not pending.is_empty():
        if pending.has_ready():
            yield next(pending)
        elif client.status in ("closing", "closed"):
            raise _lost_scheduler(where)
        else:
            time.sleep(0.1)  # as often as as_completed itself looks


def _build_design(campaign: Campaign, first: RunSpec, scenarios: list, on_build) -> None:
    """Builds the campaign's design once, before any run: its runs only find it built (and a
    design that does not build fails the campaign, not each of its runs)."""
    from omnitrack.campaign.child import link_fields
    from omnitrack.hil import variants

    fields = link_fields(campaign.link)
    variant = variants.prepare(
        campaign.design, fields["target"], fields["transport"], scenarios, on_build=on_build
    )
    if variant.sha256 != first.design_sha256:
        raise InputError(f"{campaign.design}: changed while the campaign was being set up")


def write_plots(rows: list, out: Path) -> list:
    """The campaign's figures (omnitrack.campaign.plots), none while no run has metrics."""
    from omnitrack.campaign import plots  # matplotlib loads only here

    try:
        return plots.write_plots(rows, out)
    except InputError:
        return []


def _flatten(prefix: str, value, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}", v, out)
    elif isinstance(value, list):
        if all(not isinstance(v, (dict, list)) for v in value):
            names = AXES if len(value) == 3 else range(len(value))
            for name, v in zip(names, value):
                out[f"{prefix}.{name}"] = v
    else:
        out[prefix] = value


def _row(record: dict) -> dict:
    row = {
        "run_id": record["run_id"],
        "index": record["index"],
        "scenario": record["scenario"],
        "controller": record["controller"],
        "plant": record["plant"],
        "seed": record["seed"],
        "duration_s": record["duration_s"],
        "link": record["link"],
        # the design the campaign asked for; m.design.* is the one the run's executable carried
        "design": record.get("design"),
        "design_sha256": record.get("design_sha256"),
        "plan": record.get("plan"),
        "plan_crc32": record.get("plan_crc32"),
        **{o.name: record.get(o.name) for o in run_fields.campaign_options()},
        "status": record["status"],
        "message": record.get("message"),
        "lost": record.get("lost", 0),
        "wall_s": record.get("wall_s"),
        "cpu_s": record.get("cpu_s"),
    }
    for key, value in sorted(record["overrides"].items()):
        if isinstance(value, list):
            for i, v in enumerate(value):
                row[f"p.{key}.{i}"] = v
        else:
            row[f"p.{key}"] = value
    if record.get("start_pose") is not None:
        for axis, v in zip(AXES, record["start_pose"]):
            row[f"p.start_{axis}"] = v
    metrics = record.get("metrics") or {}
    flat: dict = {}
    for key, value in metrics.items():
        if key in ("scenario", "controller", "plant", "seed"):
            continue
        _flatten(f"m.{key}", value, flat)
    if "m.mean_abs_error.x" in flat and "m.mean_position_error_m" not in flat:
        # a run scored before metrics.json had its position errors
        flat["m.mean_position_error_m"], flat["m.max_position_error_m"] = verdict.position_errors(
            metrics["mean_abs_error"], metrics["max_abs_error"]
        )
    row.update(flat)
    return row


def write_parquet(path: Path, rows: list) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns: dict = {}
    for row in rows:
        for key in row:
            columns.setdefault(key, None)
    data = {}
    for key in columns:
        values = [row.get(key) for row in rows]
        try:
            data[key] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            # a metric of one type in one run and of another in the next
            kinds = sorted({type(v).__name__ for v in values if v is not None})
            raise InputError(
                f"{path}: {key}: values of different types ({', '.join(kinds)})"
            ) from None
    table = pa.table(data) if rows else pa.table({"run_id": pa.array([], pa.string())})
    with atomic_outputs([path]) as (tmp,):
        pq.write_table(table, tmp)


def read_parquet(path) -> list:
    return records.read_runs_table(path)


def _numeric(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _finite_number(value) -> float | None:
    """The value as a float if it is a finite number, else None."""
    return float(value) if _numeric(value) and math.isfinite(value) else None


def within_limits(row: dict, limits: dict) -> bool:
    """An ok run whose every limited metric is finite and at most its limit."""
    if row["status"] != "ok":
        return False
    for key, limit in limits.items():
        value = _finite_number(row.get(f"m.{key}"))
        if value is None or value > limit:
            return False
    return True


def summarize(rows: list, limits: dict | None = None) -> dict:
    """Per controller: the runs' counts by status, the diverged runs, the fraction within the
    campaign's limits, for every numeric metric p50, p95, p99 and max over the runs that have
    it, and the worst runs with the command that reproduces each."""
    limits = limits or {}
    out: dict = {"controllers": {}}
    for controller in sorted({r["controller"] for r in rows}):
        mine = [r for r in rows if r["controller"] == controller]
        counts = {s: sum(r["status"] == s for r in mine) for s in STATUSES}
        entry = {
            "runs": len(mine),
            **counts,
            "failures": len(mine) - counts["ok"],
            # the metrics a campaign counts (metric_registry: "count"), diverged among them
            **{m.name: sum(bool(r.get(f"m.{m.name}")) for r in mine) for m in COUNTED},
            "lost_tries": sum(r.get("lost") or 0 for r in mine),
            "limits": limits,
            "within_limits": sum(within_limits(r, limits) for r in mine) / len(mine),
            "metrics": {},
            "worst": [
                {
                    "run_id": r["run_id"],
                    "status": r["status"],
                    "mean_position_error_m": r.get("m.mean_position_error_m"),
                    "command": reproduce_command(r),
                }
                for r in worst(mine)
            ],
        }
        keys = sorted({k for r in mine for k in r if metric_registry.reduced(k, "percentiles")})
        for key in keys:
            values = [r[key] for r in mine if _numeric(r.get(key))]
            values = [v for v in values if math.isfinite(v)]
            if not values:
                continue
            p = np.percentile(values, PERCENTILES)
            entry["metrics"][key[2:]] = {
                "n": len(values),
                **{f"p{q}": float(v) for q, v in zip(PERCENTILES, p)},
                "max": float(max(values)),
            }
        out["controllers"][controller] = entry
    return out


def campaign_verdict(summary: dict, must_pass: dict) -> dict:
    """Whether the campaign passed ([campaign.pass]): each judged controller has at least its
    fraction of runs ok (the one verdict of each run, logs/verdict.py); the other controllers'
    runs are a reference."""
    judged = {}
    for controller, least in must_pass.items():
        entry = summary["controllers"].get(controller, {"runs": 0, "ok": 0})
        runs, ok = entry["runs"], entry["ok"]
        judged[controller] = {
            "runs": runs,
            "ok": ok,
            "least_fraction_ok": least,
            "held": runs > 0 and ok >= least * runs,
        }
    return {
        "held": all(j["held"] for j in judged.values()),
        "judged": judged,
        "reference": sorted(set(summary["controllers"]) - set(must_pass)),
    }


def verdict_lines(verdict_of: dict) -> list:
    """The campaign's verdict as text: a line per judged controller, and the reference ones."""
    lines = []
    for controller, j in verdict_of["judged"].items():
        lines.append(
            f"{controller}: {j['ok']} of {j['runs']} runs ok, at least "
            f"{100 * j['least_fraction_ok']:g} % needed: {'held' if j['held'] else 'NOT held'}"
        )
    if verdict_of["reference"]:
        lines.append(f"{', '.join(verdict_of['reference'])}: a reference, not judged")
    return lines


def _badness(row: dict) -> float:
    """The mean position error; a run without one (it ended first) or a non-finite one ranks
    above every finite error."""
    value = _finite_number(row.get("m.mean_position_error_m"))
    return math.inf if value is None else value


def worst(rows: list, n: int = 5) -> list:
    """The n runs with the largest mean position error, worst first (ties: by run id)."""
    return sorted(rows, key=lambda r: (-_badness(r), r["run_id"]))[:n]


def _number(value) -> str:
    # repr gives the shortest text that reads back as the same double
    return repr(float(value))


def reproduce_command(row: dict) -> str:
    """The `omnitrack hil run` command that runs this campaign run again, alone."""
    args = ["omnitrack", "hil", "run", row["scenario"], "--controller", row["controller"]]
    args += ["--plant", row["plant"], "--seed", str(row["seed"])]
    if row.get("duration_s") is not None:
        args += ["--duration", _number(row["duration_s"])]
    lists: dict = {}
    for key in sorted(k for k in row if k.startswith("p.") and not k.startswith("p.start_")):
        if row[key] is None:
            continue
        name, _, wheel = key[2:].partition(".")
        if wheel:
            lists.setdefault(name, {})[int(wheel)] = row[key]
        else:
            args += ["--set", f"{name}={_number(row[key])}"]
    for name, values in sorted(lists.items()):
        args += ["--set", f"{name}=" + ",".join(_number(values[i]) for i in sorted(values))]
    pose = [row.get(f"p.start_{a}") for a in AXES]
    if all(v is not None for v in pose):
        # one word: a pose that starts with a minus sign would read as an option
        args.append("--start-pose=" + ",".join(_number(v) for v in pose))
    if row.get("design") is not None:
        args += ["--design", row["design"]]
    if row.get("plan") is not None:
        args += ["--plan", row["plan"]]
    args += run_fields.to_argv({o.name: row.get(o.name) for o in run_fields.campaign_options()})
    if row["link"] == "qemu":
        args += ["--target", "qemu"]
    else:
        args += ["--link", row["link"]]
    args += ["--out", f"build/reproduce/{row['run_id']}"]
    return shlex.join(args)


def _finite(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


SHOWN = metric_registry.table_columns()


def render(summary: dict, metrics=SHOWN, commands: bool = True) -> str:
    lines = []
    for controller, e in summary["controllers"].items():
        lines.append(
            f"{controller}: {e['runs']} runs, {e['ok']} ok, {e['failures']} failed "
            f"({e['diverged']} diverged, {e['timeout']} timed out, {e['error']} errors, "
            f"{e['lost']} lost), {e['lost_tries']} tries lost to workers"
        )
        if e.get("limits"):
            stated = ", ".join(f"{k} <= {v:g}" for k, v in e["limits"].items())
            lines.append(f"  within the limits ({stated}): {100 * e['within_limits']:.1f} %")
        lines.append(f"  {'metric':<24} {'p50':>10} {'p95':>10} {'p99':>10} {'max':>10}")
        for key in metrics or sorted(e["metrics"]):
            m = e["metrics"].get(key)
            if m is None:
                continue
            lines.append(
                f"  {key:<24} " + " ".join(f"{m[k]:>10.4g}" for k in ("p50", "p95", "p99", "max"))
            )
        if commands and e.get("worst"):
            lines.append("  worst runs (mean position error), each alone:")
            for w in e["worst"]:
                err = w["mean_position_error_m"]
                what = f"{err:.4g} m" if _numeric(err) and math.isfinite(err) else w["status"]
                lines.append(f"    {what}: {w['command']}")
    return "\n".join(lines) if lines else "no runs"
