"""What each injected fault of a run did, from its log: when the failsafe tripped, or when the
tracking recovered, measured against the fault's stated outcome (omnitrack.hil.faults).

The plant records every fault's begin and end (fault_t), the firmware's status and bridges
(actuators_t, the supervisor's unsolicited command among them) and the true state
(plant_state_t); nothing here trusts the firmware's own account of its error.
"""

import math
from typing import Any

from omnitrack.logs.reader import LogEvents
from omnitrack.messages import lcmtypes, protocol
from omnitrack.messages.registry import MalformedMessage, decode_exact


# A coasting bridge draws no current: exactly 0 A in the plant's model.
def _safe_bridges(act, pwm_period: int) -> bool:
    """Every bridge off: coast (compare 0) or brake (both low sides on, compare > 0)."""
    return all(d == 0 for d in act.direction) and all(0 <= c <= pwm_period for c in act.pwm_compare)


class _Run:
    def __init__(self, path, session):
        t = lcmtypes.load()
        kinds = {
            t.actuators_t: "act",
            t.telemetry_t: "tel",
            t.plant_state_t: "plant",
            t.fault_t: "fault",
            t.bench_info_t: "bench",
        }
        decoders = {cls._get_packed_fingerprint(): (k, cls) for cls, k in kinds.items()}
        self.commands = []  # (utime, actuators_t) in log order, unsolicited ones included
        self.x_d: dict[int, list] = {}  # seq -> desired pose
        self.plant: dict[int, Any] = {}  # seq -> plant_state_t
        self.windows = []  # (kind, begin utime, end utime or None)
        self.period_us = 1000
        for event in LogEvents(str(path)):
            entry = decoders.get(event.data[:8])
            if entry is None:
                continue
            kind, cls = entry
            try:
                m = decode_exact(cls, event.data)
            except MalformedMessage:
                continue  # a body cut short or too long, which the scorer counts
            if session is not None and m.session != session:
                continue  # another run's, or a forger's: counted by the metrics
            if kind == "bench":
                self.period_us = round(m.control_period_s * 1e6)
            elif kind == "act":
                self.commands.append(m)
            elif kind == "tel":
                self.x_d.setdefault(m.seq, m.x_d)
            elif kind == "plant":
                self.plant.setdefault(m.seq, m)
            elif kind == "fault":
                if m.active:
                    self.windows.append([m.kind, m.utime, None])
                else:
                    for w in self.windows:
                        if w[0] == m.kind and w[2] is None:
                            w[2] = m.utime
                            break


def _error(run: _Run, seq: int) -> float | None:
    d, p = run.x_d.get(seq), run.plant.get(seq)
    if d is None or p is None or d[0] != d[0]:
        return None  # not sampled (CAN's slow telemetry) or not answered
    return math.hypot(d[0] - p.x[0], d[1] - p.x[1])


def _failsafe(run, fault, begin_us, pwm_period):
    if fault.kind == "firmware_kill":
        # A dead firmware sends nothing: the plant's bridges coast, drawing no current.
        trip = next(
            (
                p.utime
                for s, p in sorted(run.plant.items())
                if p.utime > begin_us and all(c == 0.0 for c in p.current)
            ),
            None,
        )
        after = [p for p in run.plant.values() if trip is not None and p.utime >= trip]
        held = trip is not None and all(all(c == 0.0 for c in p.current) for p in after)
        return trip, held
    trip_cmd = next(
        (c for c in run.commands if c.status & protocol.STATUS_FAILSAFE and c.utime >= begin_us),
        None,
    )
    if trip_cmd is None:
        return None, False
    later = [c for c in run.commands if c.utime >= trip_cmd.utime]
    held = all(
        c.status & protocol.STATUS_FAILSAFE
        and (not c.status & protocol.STATUS_DISARMED or _safe_bridges(c, pwm_period))
        for c in later
    )
    return trip_cmd.utime, held


def outcomes(log_path, faults, pwm_period: int, session: int | None = None) -> list[dict]:
    """One dict per fault of the scenario, in its order: measured outcome and whether it holds.
    A fault is judged up to the start of the next one (or the run's end): what a later fault
    does is that fault's."""
    run = _Run(log_path, session)
    run_end = max(run.plant) * run.period_us if run.plant else 0
    starts = sorted(round(f.start_s * 1e6) for f in faults)
    out = []
    used = set()
    for fault in faults:
        row = {
            "kind": fault.kind,
            "start_s": fault.start_s,
            "duration_s": fault.duration_s,
            "expect": fault.expect,
        }
        idx = next(
            (i for i, w in enumerate(run.windows) if w[0] == fault.kind and i not in used), None
        )
        if idx is None:
            row.update(injected=False, passed=False, note="the log records no such fault")
            out.append(row)
            continue
        used.add(idx)
        _, begin, end = run.windows[idx]
        end = end if end is not None else run_end
        horizon = min([s for s in starts if s > round(fault.start_s * 1e6)] + [run_end + 1])
        trips = [
            c.utime
            for c in run.commands
            if c.status & protocol.STATUS_FAILSAFE and c.utime < horizon
        ]
        row["injected"] = True
        if fault.expect == "failsafe":
            trip, held = _failsafe(run, fault, begin, pwm_period)
            row["bound_ms"] = fault.trip_within_ms
            if trips and trips[0] < begin:
                row.update(passed=False, note="the failsafe tripped before the fault")
            elif trip is None:
                row.update(trip_ms=None, passed=False, note="the failsafe never tripped")
            else:
                row["trip_ms"] = (trip - begin) / 1000.0
                unsolicited = protocol.ACTUATORS_UNSOLICITED_SEQ
                last = max(
                    (c.utime for c in run.commands if c.seq != unsolicited and c.utime < begin),
                    default=None,
                )
                if last is not None:
                    # the watchdog counts from the last sample the firmware answered
                    row["after_last_sample_ms"] = (trip - last) / 1000.0
                row["held"] = held
                row["passed"] = row["trip_ms"] <= fault.trip_within_ms and held
                if not held:
                    row["note"] = "the bridges left the safe state after the trip"
        else:
            row["bound_s"] = fault.recover_within_s
            row["error_bound_m"] = fault.recover_error_m
            tripped = any(t >= round(fault.start_s * 1e6) for t in trips) or (
                trips and trips[0] < begin
            )
            last_bad = None
            peak = 0.0
            for seq in sorted(run.plant):
                t = seq * run.period_us
                if t < begin or t >= horizon:
                    continue
                e = _error(run, seq)
                if e is None:
                    continue
                peak = max(peak, e)
                if t >= end and e > fault.recover_error_m:
                    last_bad = t
            recover = 0.0 if last_bad is None else (last_bad + run.period_us - end) / 1e6
            row["recover_s"] = recover
            row["peak_error_m"] = peak
            long_enough = min(horizon, run_end) >= end + fault.recover_within_s * 1e6
            row["passed"] = (not tripped) and long_enough and recover <= fault.recover_within_s
            if tripped:
                row["note"] = "the failsafe tripped"
            elif not long_enough:
                row["note"] = "the next fault or the run's end comes before the recovery bound"
        out.append(row)
    return out
