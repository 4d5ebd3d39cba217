"""Run metrics from an LCM log (the bench and `omnitrack log metrics`): the run's arrays
(logs/run_record.py) scored by every metric of the registry (logs/metric_registry.py), with the
two that take longest, Theorem 1's design and the path error's local search, run side by side.

Errors are those of the TRUE pose (plant_state_t) against X_d (telemetry_t), theta wrapped to
[-pi, pi). Sums are correctly rounded (math.fsum): the same log always gives the same bits,
whatever the order they are taken in.

Given the replay's command (`replay`: the plant executable with the SIL firmware, and the
firmware's options), the telemetry scored is the host build's replay of the run's recorded inputs
(logs/replay.py), the same on every link, and the target's commands are checked against it; the
log's own telemetry then only gives the link's facts. Without it (a stand-in's log, a log made
by hand) the log's telemetry is scored.
"""

import concurrent.futures
import math
from collections.abc import Callable

import numpy as np

from omnitrack.errors import InputError
from omnitrack.logs import metric_registry, path_error, theorem1
from omnitrack.logs.replay import Replay, back_to_back, scored_run
from omnitrack.logs.replay import result as replay_result
from omnitrack.logs.run_record import read_run, require_info

# The design of a scenario, by its name: (Robot, None), or (None, why not). The bench's layer
# knows the scenario files (hil/scenario.py design_of); a caller that knows none passes None.
DesignOf = Callable[[str], tuple]
NO_DESIGN = "no design given: the firmware's robot file is not known"


def _theorem1(info, design, types, design_unknown=None, steps=1, design_of=None):
    """The evaluation of Theorem 1 for the run, or (None, why not)."""
    if steps == 0:
        return None, None
    period = info.control_period_s
    if not (math.isfinite(period) and period > 0):
        return None, f"bench_info_t.control_period_s is {period}: no finite difference"
    why = design_unknown
    if design is None and why is None:
        design, why = design_of(info.scenario) if design_of is not None else (None, NO_DESIGN)
    if design is None:
        return None, why
    if design.design != "paper":
        return None, f"{design.path} is the {design.design} design: Theorem 1 is Eq. (23)'s"
    try:
        return theorem1.Theorem1(design, period, info.controller, types), None
    except InputError as exc:
        return None, str(exc)


def compute_metrics(
    log_path,
    on_log=None,
    design=None,
    design_unknown=None,
    design_of: DesignOf | None = None,
    replay=None,
    started: Replay | None = None,
) -> dict:
    """Returns the metrics dict of the run recorded in `log_path`. `design` is the robot file
    (Robot) the firmware was built with, for Theorem 1; None: design_of(the log's scenario),
    unless `design_unknown` says why there is none. `replay`: the argv of the replay's
    executable (logs/replay.py), or a function of the log's bench_info_t that gives it, or None
    to score the log's telemetry; `started`, that replay already started (Replay.for_log) by
    a caller that had more to do before the log is read."""
    # The replay runs beside the reading, of the run the log's first bench_info_t names; it is
    # taken again if the whole log's reading names another run or another command.
    argv_of = None
    if replay is not None:
        argv_of = replay if callable(replay) else (lambda info, argv=replay: argv)
    replaying = started
    try:
        if replaying is None and argv_of is not None:
            replaying = Replay.for_log(log_path, argv_of)
        return _scored(log_path, on_log, design, design_unknown, design_of, argv_of, replaying)
    except BaseException:
        if replaying is not None:
            replaying.stop()  # a log that cannot be scored: no replay left running
        raise


def _scored(log_path, on_log, design, design_unknown, design_of, argv_of, replaying) -> dict:
    """compute_metrics' reading and scoring; argv_of: the replay's command for a bench_info_t,
    or None to score the log's telemetry."""
    run = read_run(log_path)
    if on_log is not None:
        on_log(run)  # the caller can read run.events.truncated_at and run.malformed
    if argv_of is None:
        return score(run, log_path, design, design_unknown, design_of)
    info = require_info(run, log_path)
    # the command is asked again only for another bench_info_t than the one it was started for
    if (
        replaying is None
        or not replaying.of(run)
        or (info.encode() != replaying.peeked and argv_of(info) != replaying.argv)
    ):
        if replaying is not None:
            replaying.stop()
        if run.prefix is None:
            raise InputError(f"{log_path}: the bench's message is on no <prefix>BENCH channel")
        replaying = Replay(argv_of(info), log_path, run.prefix, info.session)
    curve = path_error.curve_of(info)  # while the replay runs
    return score(run, log_path, design, design_unknown, design_of, replay_result(replaying), curve)


_CURVE_OF_INFO = object()  # score's default: the curve of the run's bench_info_t


def score(
    run,
    log_path,
    design=None,
    design_unknown=None,
    design_of=None,
    replayed=None,
    curve=_CURVE_OF_INFO,
) -> dict:
    """The metrics dict of a run's arrays (run_record.RunRecord); with `replayed`
    (replay.Replayed), of the run as the replay gives its telemetry; `curve`, the path curve of
    the run's bench_info_t (path_error.curve_of) where the caller made it already."""
    info = require_info(run, log_path)
    scored = run if replayed is None else scored_run(run, replayed)
    c = metric_registry.RunArrays(scored, info)
    if replayed is not None:
        c.back_to_back = back_to_back(run.commands, replayed.actuators)

    # Theorem 1 (its design synthesised, the run's records evaluated) beside the path search, in
    # a thread: the one holds the interpreter while the other's array operations let it go.
    def theorem1_of_run():
        bound, why_not = _theorem1(info, design, run.types, design_unknown, c.steps, design_of)
        if bound is not None:
            bound.add_records(c.tel, c.plant)
        return bound, why_not

    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        # no steps: nothing to evaluate, whatever the design
        theorem = pool.submit(theorem1_of_run)
        if curve is _CURVE_OF_INFO:
            curve = path_error.curve_of(info)
        if curve is not None and c.steps:
            # the true position's distance to the path curve
            search = path_error.LocalSearch(curve, path_error.window_segments())
            search.add_rows(np.column_stack([c.x[:, :2], c.x_d[:, :2]]))
            c.path = search.result()
        c.bound, c.why_not = theorem.result()
    return metric_registry.compute(c)
