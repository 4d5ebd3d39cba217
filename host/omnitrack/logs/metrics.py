"""Run metrics from an LCM log, streamed step by step (the bench and `omnitrack log metrics`).

Errors are those of the TRUE pose (plant_state_t) against X_d (telemetry_t), theta wrapped to
[-pi, pi). Each sum runs over steps in seq order, so the same log always gives the same bits.
"""

import math

from omnitrack.design.control import wrap_angle
from omnitrack.errors import InputError
from omnitrack.logs import path_error, theorem1
from omnitrack.logs.steps import RunLog
from omnitrack.messages import protocol

# |u_i| above u_limit by more than this counts as saturated (one Q11.20 LSB is 1e-6).
SATURATION_EPS = 1e-6


def _theorem1(info, design, types, design_unknown=None):
    """The evaluation of Theorem 1 for the run, or (None, why not)."""
    period = info.control_period_s
    if not (math.isfinite(period) and period > 0):
        return None, f"bench_info_t.control_period_s is {period}: no finite difference"
    why = design_unknown
    if design is None and why is None:
        design, why = theorem1.scenario_design(info.scenario)
    if design is None:
        return None, why
    if design.design != "paper":
        return None, f"{design.path} is the {design.design} design: Theorem 1 is Eq. (23)'s"
    try:
        return theorem1.Theorem1(design, period, info.controller, types), None
    except InputError as exc:
        return None, str(exc)


def compute_metrics(
    log_path, progress=False, on_log=None, design=None, design_unknown=None
) -> dict:
    """Returns the metrics dict of the run recorded in `log_path`. `design` is the robot file
    (Robot) the firmware was built with, for Theorem 1; None: the one the log's scenario,
    hil/scenarios/<name>.toml, names, unless `design_unknown` says why there is none."""
    log = RunLog(log_path, progress=progress)
    # telemetry_t.status bits, bound once: the loop below runs once per step
    err_mask, disarmed_bit = protocol.STATUS_ERR_MASK, protocol.STATUS_DISARMED
    if on_log is not None:
        on_log(log)  # the caller can read log.events.truncated_at afterwards
    sum_abs = [0.0, 0.0, 0.0]
    max_abs = [0.0, 0.0, 0.0]
    urU = 0.0
    uhRuh = 0.0
    saturated = 0
    peak_u = 0.0
    door_max = 0.0
    door_steps = 0
    steps = 0
    disarmed = 0
    status_errors = 0
    failsafe_bit, fault_mask = protocol.STATUS_FAILSAFE, protocol.STATUS_FAULT_MASK
    failsafe_step = None  # the first step answered in the safe state
    foreign_bit = protocol.STATUS_FOREIGN
    foreign_reported = 0  # steps whose reply says the firmware refused a foreign message
    fault_causes = 0
    first_utime: int | None = None
    last_utime = 0
    finite = True
    n_err = n_u = 0  # steps whose telemetry carried X_d, and u
    path_sum = path_max = 0.0  # the true position's distance to the path curve
    n_path = 0
    search = None  # path_error.LocalSearch
    time_lag = None
    info = None
    bound = why_not = None  # Theorem 1's evaluation, or why there is none
    for step in log.steps():
        if info is None:
            info = log.info
            if info is None:
                raise InputError(f"{log_path}: no bench_info_t before the first step")
            period = info.control_period_s
            r = info.r_weight
            door = info.has_door
            if door:
                cx, cy = info.door_centre
                ch, sh = math.cos(info.door_heading), math.sin(info.door_heading)
            bound, why_not = _theorem1(info, design, log.types, design_unknown)
            curve = path_error.curve_of(info)
            if curve is not None:
                search = path_error.LocalSearch(curve, path_error.window_segments())
        tel, pl = step.telemetry, step.plant
        if bound is not None:
            bound.add(step)
        # A link that carries X_d and u only on some steps (CAN's slow telemetry) leaves them
        # NaN on the others: those steps are not sampled; the firmware never sends a NaN.
        sampled = all(v == v for v in tel.x_d)
        e = [tel.x_d[0] - pl.x[0], tel.x_d[1] - pl.x[1], wrap_angle(tel.x_d[2] - pl.x[2])]
        if sampled:
            n_err += 1
            for i in range(3):
                a = abs(e[i])
                sum_abs[i] += a
                if a > max_abs[i] or a != a:
                    max_abs[i] = a
        if search is not None:
            search.add(pl.x[0], pl.x[1], tel.x_d[0], tel.x_d[1])
        lag = tel.time_lag
        if math.isfinite(lag):  # CAN carries it on the slow telemetry's steps only
            time_lag = lag
        d = tel.duty
        urU += period * sum(d[i] * r[i][j] * d[j] for i in range(3) for j in range(3))
        h = tel.u_h
        uhRuh += period * sum(h[i] * r[i][j] * h[j] for i in range(3) for j in range(3))
        u_abs = max(abs(tel.u[0]), abs(tel.u[1]), abs(tel.u[2]))
        u_sampled = all(v == v for v in tel.u)
        if u_sampled:
            n_u += 1
            peak_u = max(peak_u, u_abs)
            if u_abs > info.u_limit + SATURATION_EPS:
                saturated += 1
        if door:
            dx, dy = pl.x[0] - cx, pl.x[1] - cy
            along, lateral = dx * ch + dy * sh, -dx * sh + dy * ch
            if abs(along) <= info.door_depth_m / 2:
                # The desired path runs along the door's centre line through the frame, so the
                # path error there is C's distance from that line: what the clearance bounds.
                door_steps += 1
                door_max = max(door_max, abs(lateral))
        finite = (
            finite
            and all(math.isfinite(v) for v in (e if sampled else pl.x))
            and (math.isfinite(u_abs) or not u_sampled)
        )
        status_errors |= tel.status & err_mask
        disarmed += bool(tel.status & disarmed_bit)
        foreign_reported += bool(tel.status & foreign_bit)
        if tel.status & failsafe_bit:
            fault_causes |= tel.status & fault_mask
            if failsafe_step is None:
                failsafe_step = step.seq
        steps += 1
        if first_utime is None:
            first_utime = step.log_utime
        last_utime = step.log_utime
    if info is None:
        info = log.info
        if info is None:
            raise InputError(f"{log_path}: not a bench log: no bench_info_t")
    final = log.final_plant
    if search is not None:
        path_sum, path_max, n_path = search.result()
    position_error = math.hypot(max_abs[0], max_abs[1])
    diverged = not finite or position_error > info.divergence_error_m
    # the scenario's bound holds for the distance to the path as it does for the set point's
    off_path = n_path > 0 and not path_max <= info.divergence_error_m
    # From the first answered step to the last: start-up and shut-down are not stepping.
    wall = (last_utime - first_utime) / 1e6 if steps > 1 and first_utime is not None else 0.0
    metrics = {
        "scenario": info.scenario,
        "controller": info.controller,
        "plant": info.plant,
        "seed": info.seed,
        "steps": steps,
        "expected_steps": info.steps,
        "missing_steps": info.steps - steps,
        "simulated_s": steps * info.control_period_s,
        "mean_abs_error": [s / max(n_err, 1) for s in sum_abs],
        "max_abs_error": max_abs,
        # Section 6's energy, with U the command sent to the bridges (normalised, not joules).
        "energy_uRu": urU,
        # The U_H^T R U_H term of the cost of Eq. (26).
        "energy_uhRuh": uhRuh,
        "energy_electrical_J": final.energy_electrical_j if final is not None else float("nan"),
        "saturated_fraction": saturated / max(n_u, 1),
        "peak_abs_u": peak_u,
        "u_limit": info.u_limit,
        "diverged": diverged,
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
        clearance = (info.door_width_m - info.robot_width_m) / 2
        metrics["door"] = {
            "max_path_error_m": door_max,
            "clearance_m": clearance,
            "steps_in_frame": door_steps,
            "passes": door_steps > 0 and door_max < clearance,
        }
    # the clock ticks' answers are unsolicited too: only one in the safe state is a trip
    first_safe = next((c for c in log.unsolicited if c.status & failsafe_bit), None)
    if first_safe is not None:
        fault_causes |= first_safe.status & fault_mask
    metrics["failsafe"] = {
        # the supervisor's first safe-state reply, and its unsolicited command between samples
        "tripped": failsafe_step is not None or first_safe is not None,
        "first_step": failsafe_step,
        "unsolicited_utime_us": first_safe.utime if first_safe is not None else None,
        "causes": fault_causes,
    }
    # Both sides of the dissipation inequality behind Eq. (25) (docs/theorem1.md).
    metrics["theorem1"] = (
        bound.result(final) if bound is not None else theorem1.not_evaluated(why_not or "no steps")
    )
    # Messages of another session, and second messages for a step that differ from the first.
    metrics["foreign_messages"] = log.foreign
    metrics["conflicting_messages"] = log.conflicts
    metrics["foreign_reported_steps"] = foreign_reported
    # Messages of a run type whose body is not one message of it: no run's own process sends
    # one, so somebody else is on the bus.
    metrics["malformed_messages"] = log.malformed.count
    metrics["ok"] = (
        steps == info.steps
        and not diverged
        and path_failure(metrics, info.divergence_error_m) is None
        and steps > 0
        and disarmed == 0
        and log.foreign == 0
        and log.conflicts == 0
        and foreign_reported == 0
        and log.malformed.count == 0
    )
    return metrics


def path_failure(metrics: dict, limit_m: float) -> str | None:
    """Why the run's path error fails it, or None: beyond the scenario's divergence bound, or,
    in a door frame the robot entered, not within the clearance the frame leaves it."""
    if metrics.get("off_path"):
        return (
            f"the run left its path: max path error {metrics['max_path_error_m']:.3g} m "
            f"(limit {limit_m} m)"
        )
    door = metrics.get("door")
    if door is not None and door["steps_in_frame"] > 0 and not door["passes"]:
        return (
            f"the robot hit the door frame: path error {door['max_path_error_m']:.3g} m in the "
            f"frame (clearance {door['clearance_m']:.3g} m)"
        )
    return None
