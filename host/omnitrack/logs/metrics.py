"""Run metrics from an LCM log (the bench and `omnitrack log metrics`), each an array computation
over the run's steps (logs/run_record.py), or a small accumulator where it is sequential (the path
error's local search).

Errors are those of the TRUE pose (plant_state_t) against X_d (telemetry_t), theta wrapped to
[-pi, pi). Sums are correctly rounded (math.fsum): the same log always gives the same bits,
whatever the order they are taken in.
"""

import concurrent.futures
import math
from collections.abc import Callable

import numpy as np

from omnitrack.design.control import wrap_angles
from omnitrack.errors import InputError
from omnitrack.logs import path_error, theorem1, verdict
from omnitrack.logs.run_record import read_run, require_info
from omnitrack.messages import protocol

# |u_i| above u_limit by more than this counts as saturated (one Q11.20 LSB is 1e-6).
SATURATION_EPS = 1e-6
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
    log_path, on_log=None, design=None, design_unknown=None, design_of: DesignOf | None = None
) -> dict:
    """Returns the metrics dict of the run recorded in `log_path`. `design` is the robot file
    (Robot) the firmware was built with, for Theorem 1; None: design_of(the log's scenario),
    unless `design_unknown` says why there is none."""
    run = read_run(log_path)
    if on_log is not None:
        on_log(run)  # the caller can read run.events.truncated_at and run.malformed
    return score(run, log_path, design, design_unknown, design_of)


def _fsum(a) -> float:
    """The correctly rounded sum: the same bits whatever the order of the terms."""
    return math.fsum(np.asarray(a, dtype=np.float64).tolist())


def _max(a) -> float:
    """max(0, a), NaN if any term is NaN."""
    return float(max(0.0, np.max(a))) if len(a) else 0.0


def _quadratic_sum(r, rows) -> float:
    """sum over rows x of x^T r x."""
    return _fsum(theorem1.quadratic(r, [rows[:, i] for i in range(3)])) if len(rows) else 0.0


def score(run, log_path, design=None, design_unknown=None, design_of=None) -> dict:
    """The metrics dict of a run's arrays (run_record.RunRecord)."""
    info = require_info(run, log_path)
    tel, pl = run.telemetry, run.plant
    steps = len(tel)
    period = info.control_period_s
    x_d = tel["x_d"].astype(np.float64)
    x = pl["x"].astype(np.float64)
    u = tel["u"].astype(np.float64)
    status = tel["status"].astype(np.int64)
    # A link that carries X_d and u only on some steps (CAN's slow telemetry) leaves them NaN on
    # the others: those steps are not sampled; the firmware never sends a NaN.
    sampled = ~np.isnan(x_d).any(axis=1)
    e = x_d - x
    e[:, 2] = wrap_angles(e[:, 2])
    abs_e = np.abs(e[sampled])
    n_err = len(abs_e)
    sum_abs = [_fsum(abs_e[:, i]) for i in range(3)]
    max_abs = [_max(abs_e[:, i]) for i in range(3)]
    u_sampled = ~np.isnan(u).any(axis=1)
    u_abs = np.abs(u).max(axis=1)
    n_u = int(u_sampled.sum())
    peak_u = _max(u_abs[u_sampled])
    saturated = int(np.count_nonzero(u_abs[u_sampled] > info.u_limit + SATURATION_EPS))
    finite = bool(
        np.all(np.where(sampled[:, None], np.isfinite(e), np.isfinite(x)))
        and np.all(np.isfinite(u_abs) | ~u_sampled)
    )
    lags = tel["time_lag"].astype(np.float64)
    lags = lags[np.isfinite(lags)]  # CAN carries it on the slow telemetry's steps only
    time_lag = float(lags[-1]) if len(lags) else None
    r = info.r_weight
    urU = period * _quadratic_sum(r, tel["duty"].astype(np.float64))
    uhRuh = period * _quadratic_sum(r, tel["u_h"].astype(np.float64))
    failsafe_bit, fault_mask = protocol.STATUS_FAILSAFE, protocol.STATUS_FAULT_MASK
    tripped = np.flatnonzero(status & failsafe_bit)
    failsafe_step = int(tel["seq"][tripped[0]]) if len(tripped) else None
    fault_causes = int(np.bitwise_or.reduce(status[tripped] & fault_mask)) if len(tripped) else 0
    status_errors = int(np.bitwise_or.reduce(status & protocol.STATUS_ERR_MASK)) if steps else 0
    disarmed = int(np.count_nonzero(status & protocol.STATUS_DISARMED))
    foreign_reported = int(np.count_nonzero(status & protocol.STATUS_FOREIGN))
    # Theorem 1's design is synthesised beside the path search, in a thread: the one holds the
    # interpreter while the other's array operations let it go.
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        # no steps: nothing to evaluate, whatever the design
        theorem = pool.submit(_theorem1, info, design, run.types, design_unknown, steps, design_of)
        path_sum = path_max = 0.0  # the true position's distance to the path curve
        n_path = 0
        curve = path_error.curve_of(info)
        if curve is not None and steps:
            search = path_error.LocalSearch(curve, path_error.window_segments())
            search.add_rows(np.column_stack([x[:, :2], x_d[:, :2]]))
            path_sum, path_max, n_path = search.result()
        bound, why_not = theorem.result()
    if bound is not None:
        bound.add_records(tel, pl)
    final = run.final_plant
    mean_abs = [s / max(n_err, 1) for s in sum_abs]
    mean_position, position_error = verdict.position_errors(mean_abs, max_abs)
    diverged = not finite or position_error > info.divergence_error_m
    # the scenario's bound holds for the distance to the path as it does for the set point's
    off_path = n_path > 0 and not path_max <= info.divergence_error_m
    # From the first answered step to the last: start-up and shut-down are not stepping.
    wall = (int(run.utime[-1]) - int(run.utime[0])) / 1e6 if steps > 1 else 0.0
    metrics = {
        "scenario": info.scenario,
        "controller": info.controller,
        "plant": info.plant,
        "seed": info.seed,
        "steps": steps,
        "expected_steps": info.steps,
        "missing_steps": info.steps - steps,
        "simulated_s": steps * info.control_period_s,
        "mean_abs_error": mean_abs,
        "max_abs_error": max_abs,
        # the norms of the x and y parts of the two above, m
        "mean_position_error_m": mean_position,
        "max_position_error_m": position_error,
        # Section 6's energy, with U the command sent to the bridges (normalised, not joules).
        "energy_uRu": urU,
        # The U_H^T R U_H term of the cost of Eq. (26).
        "energy_uhRuh": uhRuh,
        "energy_electrical_J": (
            float(final.energy_electrical_j) if final is not None else float("nan")
        ),
        "saturated_fraction": saturated / max(n_u, 1),
        "peak_abs_u": peak_u,
        "u_limit": info.u_limit,
        "diverged": diverged,
        # the position and path error beyond which a run has diverged, m (the scenario's)
        "divergence_error_m": info.divergence_error_m,
        # Steps the firmware answered with its bridges off, and the union of its error bits.
        "disarmed_steps": disarmed,
        "status_errors": status_errors,
        # Simulated seconds per second of the logger's receive clock: the one figure here that
        # depends on the machine, left out of determinism comparisons.
        "realtime_factor": (steps - 1) * info.control_period_s / wall if wall > 0 else 0.0,
        # The true position's distance to the path's curve (logs/path_error.py), whatever the
        # set point's progress along it; None for a path the log does not describe.
        "mean_path_error_m": path_sum / n_path if n_path else None,
        "max_path_error_m": path_max if n_path else None,
        # The path error beyond the scenario's divergence_error_m (limits), which fails the run.
        "off_path": off_path,
        # How far the path's clock lagged the wall clock at the last step that carried it (time
        # scaling; over CAN the last tenth step), s.
        "time_lag_s": time_lag,
    }
    if info.has_door:
        metrics["door"] = _door(info, x)
    # the clock ticks' answers are unsolicited too: only one in the safe state is a trip
    safe = np.flatnonzero(run.unsolicited["status"] & failsafe_bit)
    first_safe = run.unsolicited[safe[0]] if len(safe) else None
    if first_safe is not None:
        fault_causes |= int(first_safe["status"]) & fault_mask
    metrics["failsafe"] = {
        # the supervisor's first safe-state reply, and its unsolicited command between samples
        "tripped": failsafe_step is not None or first_safe is not None,
        "first_step": failsafe_step,
        "unsolicited_utime_us": int(first_safe["utime"]) if first_safe is not None else None,
        "causes": fault_causes,
    }
    # Both sides of the dissipation inequality behind Eq. (25) (docs/theorem1.md).
    metrics["theorem1"] = (
        bound.result(final) if bound is not None else theorem1.not_evaluated(why_not or "no steps")
    )
    # Messages of another session, and second messages for a step that differ from the first.
    metrics["foreign_messages"] = run.foreign
    metrics["conflicting_messages"] = run.conflicts
    metrics["foreign_reported_steps"] = foreign_reported
    # Messages of a run type whose body is not one message of it: no run's own process sends
    # one, so somebody else is on the bus.
    metrics["malformed_messages"] = run.malformed.count
    # the one verdict (logs/verdict.py): a bench run's faults and what its plant saw are the
    # bench's to add, and it judges again with them
    metrics["ok"] = verdict.judge(metrics) is None
    return metrics


def _door(info, x) -> dict:
    """The path error in the door frame: C's distance from the door's centre line, along which
    the desired path runs through the frame, on the steps C is within the frame's depth."""
    ch, sh = math.cos(info.door_heading), math.sin(info.door_heading)
    dx, dy = x[:, 0] - info.door_centre[0], x[:, 1] - info.door_centre[1]
    along, lateral = dx * ch + dy * sh, -dx * sh + dy * ch
    inside = np.abs(along) <= info.door_depth_m / 2
    lateral = np.abs(lateral[inside])
    door_max = float(np.max(lateral[~np.isnan(lateral)], initial=0.0))
    clearance = (info.door_width_m - info.robot_width_m) / 2
    steps = int(inside.sum())
    return {
        "max_path_error_m": door_max,
        "clearance_m": clearance,
        "steps_in_frame": steps,
        "passes": steps > 0 and door_max < clearance,
    }
