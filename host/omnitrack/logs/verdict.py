"""The one judgement of a run: whether it passed, and if not, the one line that says why. The
bench, `omnitrack hil`'s printout, `omnitrack log metrics`, campaigns and `make demo` all ask
judge(); none decides on its own.

A run passes when the target sent the bridges the host build of the core gives for its inputs
(the back-to-back check, logs/replay.py), no second sender spoke for it, it has every step, and
then:
- with faults injected, each fault had its stated outcome (the steps lost and disarmed that a
  fault causes are expected);
- without, the failsafe never tripped, the bridges were never disarmed, it did not diverge and
  it kept to its path (and, in a door frame, within the frame's clearance).
"""

import math


def causes(bits: int) -> str:
    """The failsafe's causes (status bits) in words."""
    # the generated constants, imported here: `omnitrack --help` and the gains need no build
    from omnitrack.messages import protocol

    names = {
        protocol.STATUS_ERR_ENCODER: "an encoder step no wheel can make",
        protocol.STATUS_FAULT_LINK: "no sample within the link timeout",
        protocol.STATUS_FAULT_STALL: "a wheel at the duty limit without turning",
        protocol.STATUS_FAULT_TRACKING: "the position error beyond its bound",
        protocol.STATUS_FAULT_CONFLICT: "two different samples for one step",
    }
    found = [text for bit, text in names.items() if bits & bit]
    return "; ".join(found) or f"status 0x{bits:05x}"


def position_errors(mean_abs_error, max_abs_error) -> tuple[float, float]:
    """(mean, max) position error, m: the norms of the x and y components of the run's mean and
    max |e| (metrics.json's mean_position_error_m and max_position_error_m)."""
    return math.hypot(mean_abs_error[0], mean_abs_error[1]), math.hypot(
        max_abs_error[0], max_abs_error[1]
    )


def path_failure(metrics: dict) -> str | None:
    """Why the run's path error fails it, or None: beyond the scenario's divergence bound, or,
    in a door frame the robot entered, not within the clearance the frame leaves it."""
    if metrics.get("off_path"):
        return (
            f"the run left its path: max path error {metrics['max_path_error_m']:.3g} m "
            f"(limit {metrics['divergence_error_m']} m)"
        )
    door = metrics.get("door")
    if door is not None and door["steps_in_frame"] > 0 and not door["passes"]:
        return (
            f"the robot hit the door frame: path error {door['max_path_error_m']:.3g} m in the "
            f"frame (clearance {door['clearance_m']:.3g} m)"
        )
    return None


def strangers(metrics: dict, plant_saw: dict | None = None) -> str | None:
    """The messages on the run's channels that failed their check (another session, a body
    that is not one message), named in the run's line; None if there were none. They fail no
    run: none of them reaches the score. `plant_saw`: the plant's counts (default: those the
    bench put in metrics.json's link section)."""
    link = metrics["link"]
    saw = plant_saw if plant_saw is not None else link.get("plant_saw", {})
    foreign = link["foreign_messages"] + link["foreign_reported_steps"] + saw.get("foreign", 0)
    malformed = link["malformed_messages"] + saw.get("malformed", 0)
    if foreign or malformed:
        return (
            f"refused on the run's channels: {foreign} of another session, {malformed} "
            f"malformed (docs/security.md)"
        )
    return None


def _second_sender(metrics: dict, plant_saw: dict) -> str | None:
    conflicts = metrics["link"]["conflicting_messages"] + plant_saw.get("conflicts", 0)
    if conflicts:
        return (
            f"a second sender on the run's channels: {conflicts} messages of the run's session "
            f"for a step, unlike the first (docs/security.md)"
        )
    return None


def _back_to_back(metrics: dict) -> str | None:
    check = metrics.get("back_to_back")
    if check is None or not check["differ"]:
        return None
    return (
        f"back-to-back: the target's bridges differ from the host build's in {check['differ']} "
        f"of {check['steps']} steps, first at {check['first_difference']}"
    )


def _fault_missed(faults: list) -> str | None:
    missed = [f for f in faults if not f["passed"]]
    if not missed:
        return None
    f = missed[0]
    measured = (
        f"tripped after {f['trip_ms']} ms (bound {f['bound_ms']} ms)"
        if f.get("trip_ms") is not None
        else f"recovered after {f['recover_s']:.3g} s (bound {f['bound_s']} s)"
        if "recover_s" in f
        else ""
    )
    why = "; ".join(x for x in (f.get("note"), measured) if x)
    return f"fault {f['kind']} at {f['start_s']} s: {why}"


def judge(metrics: dict, plant_saw: dict | None = None) -> str | None:
    """None if the run passed; else why not, in one line. `metrics` is metrics.json's dict (with
    its faults' outcomes, if any were injected); `plant_saw`, what the plant counted of strange
    messages (timing.json's plant_saw)."""
    # a second sender first: what it sent is what the back-to-back check then finds
    failed = _second_sender(metrics, plant_saw or {}) or _back_to_back(metrics)
    if failed is not None:
        return failed
    if metrics.get("faults"):
        return _fault_missed(metrics["faults"])
    if metrics["steps"] == 0:
        return "no step was answered"
    if metrics["missing_steps"] > 0:
        return f"lost steps: the log holds {metrics['steps']} of {metrics['expected_steps']} steps"
    if metrics["missing_steps"] < 0:
        return f"the log holds {metrics['steps']} steps of a run of {metrics['expected_steps']}"
    fs = metrics["failsafe"]
    if fs["tripped"]:
        return (
            f"the failsafe tripped at step {fs['first_step']} ({causes(fs['causes'])}) and held "
            f"the bridges in the safe state"
        )
    if metrics["disarmed_steps"] > 0:
        return (
            f"the firmware disarmed the bridges in {metrics['disarmed_steps']} of "
            f"{metrics['steps']} steps (status error bits 0x{metrics['status_errors']:04x})"
        )
    if metrics["diverged"]:
        return (
            f"the run diverged: max position error {metrics['max_position_error_m']:.3g} m "
            f"(limit {metrics['divergence_error_m']} m)"
        )
    return path_failure(metrics)
