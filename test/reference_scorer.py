"""The tests' reference scorer: the scorer omnitrack had before its scoring became array
computations (omnitrack.logs.metrics, omnitrack.logs.run_record), kept as it was: a log streamed
message by message through lcm-gen's decoders, steps paired one by one (RunLog), every metric an
accumulator over them, and the path error's local search position by position (StepSearch).
The production scorer's metrics must equal these within 1e-12 relative on every scenario, and
on logs of repeats, conflicts and foreign sessions."""

import dataclasses
import math
import struct

import numpy as np
import pytest

from omnitrack.design.control import wrap_angle
from omnitrack.errors import InputError
from omnitrack.logs import metrics as metrics_module
from omnitrack.logs import path_error, theorem1, verdict
from omnitrack.logs.malformed import Malformed
from omnitrack.logs.reader import LogEvents
from omnitrack.messages import lcmtypes, protocol
from omnitrack.messages.registry import MalformedMessage, decode_exact, fixed_size

WINDOW = 4096  # steps whose first messages are kept to tell a replay from a second sender
_SESSION_SEQ = struct.Struct(">qi")  # actuators_t: session and seq after fingerprint and utime


@dataclasses.dataclass
class Step:
    seq: int
    telemetry: object  # telemetry_t of step seq
    plant: object  # plant_state_t at t_seq
    log_utime: int  # logger's receive time of the later of the two, microseconds
    telemetry_data: bytes = b""  # the encoded messages the two were decoded from
    plant_data: bytes = b""


class RunLog:
    """One pass over a log: call steps() once; info, final_plant and duplicates are set as it
    goes."""

    def __init__(self, path, progress=False):
        self.path = str(path)
        self.events = LogEvents(self.path, progress=progress)  # truncated_at is known after steps()
        self.types = lcmtypes.load()
        self.info = None  # bench_info_t
        self.final_plant = None  # plant_state_t with the highest seq
        self.duplicates = 0  # identical repeats: a replayed answer
        # Messages of another session (not this run's: ignored), and second messages for one
        # step that differ from the first (a second sender): either makes the run not ok.
        self.foreign = 0
        self.conflicts = 0
        self.unsolicited = []  # the supervisor's actuators_t sent between samples (seq -1)
        # bodies that are not one message of their fingerprint's type: skipped
        self.malformed = Malformed(self.path)

    def _first_session(self, decoders):
        """The session of the log's first well-formed bench_info_t, or None."""
        for event in LogEvents(self.path):
            entry = decoders.get(event.data[:8])
            if entry is not None and entry[0] == "BENCH":
                try:
                    return decode_exact(entry[1], event.data).session
                except MalformedMessage:
                    continue
        return None

    def steps(self):
        t = self.types
        unsolicited_seq = protocol.ACTUATORS_UNSOLICITED_SEQ  # read once: the loop is hot
        # messages are told apart by their type's fingerprint, so any channel names will do
        decoders = {
            cls._get_packed_fingerprint(): (kind, cls)
            for kind, cls in (
                ("TELEMETRY", t.telemetry_t),
                ("PLANT", t.plant_state_t),
                ("BENCH", t.bench_info_t),
                ("ACTUATORS", t.actuators_t),
            )
        }
        # The bench's session tells a foreign message wherever it is in the log: found first.
        own = self._first_session(decoders)
        pending: dict[str, dict] = {"TELEMETRY": {}, "PLANT": {}}
        paired_max = -1  # steps complete in seq order: later copies of them are repeats
        # the bytes of each step's first message per kind, for the last WINDOW steps
        first: dict[str, dict[int, bytes]] = {"TELEMETRY": {}, "PLANT": {}, "ACTUATORS": {}}
        actuators_size = fixed_size(t.actuators_t)
        for event in self.events:
            entry = decoders.get(event.data[:8])
            if entry is None:
                continue
            kind, cls = entry
            if kind == "ACTUATORS":
                # Most of a log: judged from its header alone (utime, session, seq), and its
                # bytes; decoded only when it answers no sample.
                if len(event.data) != actuators_size:
                    self.malformed.add(event.channel)
                    continue
                session, seq = _SESSION_SEQ.unpack_from(event.data, 16)
                if own is not None and session != own:
                    self.foreign += 1
                    continue
                if seq == unsolicited_seq:
                    self.unsolicited.append(decode_exact(cls, event.data))
                    continue
                seen = first[kind]
                if seq in seen:
                    self.conflicts += seen[seq] != event.data
                else:
                    seen[seq] = event.data
                    seen.pop(seq - WINDOW, None)  # steps come in order: forget the old ones
                continue
            try:
                msg = decode_exact(cls, event.data)
            except MalformedMessage:
                self.malformed.add(event.channel)
                continue
            if kind == "BENCH":
                if self.info is None:
                    self.info = msg
                elif msg.session != self.info.session:
                    self.foreign += 1
                continue
            if own is not None and msg.session != own:
                self.foreign += 1
                continue
            seen = first[kind]
            body = event.data
            if msg.seq in seen:
                if seen[msg.seq] != body:
                    self.conflicts += 1
                continue_pairing = False
            else:
                seen[msg.seq] = body
                seen.pop(msg.seq - WINDOW, None)
                continue_pairing = True
            if not continue_pairing:
                self.duplicates += 1
                continue
            if kind == "PLANT" and (self.final_plant is None or msg.seq > self.final_plant.seq):
                self.final_plant = msg
            other = "PLANT" if kind == "TELEMETRY" else "TELEMETRY"
            if msg.seq in pending[other]:
                pair = ((msg, body), pending[other].pop(msg.seq))
                (tel, tel_body), (plant, plant_body) = pair if kind == "TELEMETRY" else pair[::-1]
                paired_max = max(paired_max, msg.seq)
                if self.info is not None and plant.session != self.info.session:
                    self.foreign += 1  # a state that preceded the bench's message
                    continue
                yield Step(msg.seq, tel, plant, event.timestamp, tel_body, plant_body)
            elif msg.seq in pending[kind] or msg.seq <= paired_max:
                self.duplicates += 1
            else:
                pending[kind][msg.seq] = (msg, body)


class StepSearch:
    """Distances to a curve along a run: each position's is the shortest to the segments within
    `window` of the last position's closest segment, and no more than `window` behind the
    farthest one reached: the robot's part of the path is where it came along, so at a cusp, where
    the path turns back along itself, the search goes on to the side that leads on instead of
    back up the one it came by. The first position's search is around the curve's start.

    The set point, where it is known, is followed along the curve too: it lies on the curve, so
    the robot's distance to it bounds the robot's distance to the curve. The search has lost the
    robot's part when the robot is farther from that part than from the set point (a saturated
    robot cuts across a loop), or when the nearest segment it may take is the farthest back it
    may go and the one behind is nearer still (a robot that turned short of a cusp leaves along
    the side that leads on while the search would follow the side it came by backwards). It then
    takes the nearest segment from where it was to `reach` ahead, or to just past the set
    point's where that is farther, and goes on from there. The distance recorded never exceeds
    the set point's plus the set point's own to its segment (a micrometre's rounding); `excess`
    is the most the search itself gave above that (at most RESTART_M, a float's rounding).

    Positions are taken in blocks of BLOCK, whose distances to the segments the block can reach
    are computed at once; each position then takes its own window of them."""

    BLOCK = 128
    RESTART_M = 1e-9  # more than the bound's own rounding: the search has lost its part

    def __init__(self, curve, window: int, keep: bool = False):
        if window < 1:
            raise ValueError("the search window must hold a segment")
        self.curve, self.window = curve, window
        self.reach = path_error.reach_segments()
        self.k = self.k_max = 0  # segment numbers, unwrapped on a periodic curve
        self.k_set: int | None = None  # the set point's segment, once one is known
        self.set_on_curve = True  # off it, a set point is looked for again once it is back
        self.pending: list = []
        self.total, self.worst, self.count = 0.0, 0.0, 0
        self.restarts = 0  # searches started again between their part and the set point's
        self.excess = -math.inf  # the most a distance the search found exceeded its bound
        self.kept: list | None = [] if keep else None  # keep: each position's distance

    def add(self, x: float, y: float, xd: float = math.nan, yd: float = math.nan) -> None:
        """The robot's position, and the set point's where it is known (else NaN)."""
        self.pending.append((x, y, xd, yd))
        if len(self.pending) >= self.BLOCK:
            self._flush()

    def result(self) -> tuple[float, float, int]:
        """(sum, max, count) of the distances of every position added."""
        self._flush()
        return self.total, self.worst, self.count

    def window_of(self) -> tuple[int, int]:
        """The segment numbers [a, b) the next position is searched in."""
        a = max(self.k - self.window, self.k_max - self.window)
        return self._clip(a, self.k + self.window + 1)

    def follow_set_point(self, x: float, y: float) -> float:
        """Moves the set point's segment to the nearest one it can reach from the last by steps
        to a neighbour that is nearer, at most `window` of them (a set point moves on by less
        than a segment a step); one left off the curve by that (a set point that jumped, as a
        restarted firmware's may) is looked for on the whole curve. Returns the distance."""
        k, d = self._climb(0 if self.k_set is None else self.k_set, x, y)
        if d > path_error.ON_CURVE_M and self.set_on_curve:
            k, d = self._whole_curve(k, x, y)
        self.set_on_curve = d <= path_error.ON_CURVE_M
        self.k_set = k
        return d

    def _climb(self, k: int, x: float, y: float) -> tuple[int, float]:
        curve = self.curve
        d = curve.distance(k, x, y)
        for _ in range(self.window):
            for nk in (k + 1, k - 1):
                if curve.has(nk):
                    dn = curve.distance(nk, x, y)
                    if dn < d:
                        k, d = nk, dn
                        break
            else:
                break
        return k, d

    def _whole_curve(self, near: int, x: float, y: float) -> tuple[int, float]:
        """The nearest segment of the whole curve; on a periodic one, numbered nearest `near`."""
        n = self.curve.n
        k, d = self.curve.nearest(x, y, 0, n)
        if self.curve.periodic:
            k = near + (k - near + n // 2) % n - n // 2
        return k, d

    def _clip(self, lo: int, hi: int) -> tuple[int, int]:
        if self.curve.periodic:
            return lo, hi
        return max(lo, 0), min(hi, self.curve.n)

    def _bounds(self, rows: np.ndarray) -> tuple[np.ndarray, list]:
        """Per row (x, y, xd, yd): the bound its set point puts on its distance to the polyline,
        the distance to the set point and on from there to the set point's segment (inf where
        the set point is not known), and that segment (None before the first known)."""
        caps = np.full(len(rows), math.inf)
        segments: list[int | None] = []
        for i, (x, y, xd, yd) in enumerate(rows.tolist()):
            if math.isfinite(xd) and math.isfinite(yd):
                caps[i] = math.hypot(x - xd, y - yd) + self.follow_set_point(xd, yd)
            segments.append(self.k_set)
        return caps, segments

    def _flush(self) -> None:
        rows = np.asarray(self.pending, dtype=float).reshape(-1, 4)
        self.pending = []
        caps, set_segments = self._bounds(rows)
        xy = rows[:, :2]
        reach = 2 * self.window  # how far the block's windows may wander before it is redone
        j, ahead = 0, len(xy)
        while j < len(xy):
            lo, hi = self._clip(self.k - self.window - reach, self.k + self.window + reach + 1)
            table = self.curve.distances(xy[j : j + ahead], self.curve.segments(lo, hi))
            done = self._measure(xy[j:], table, lo, hi, caps[j:], set_segments[j:])
            j += done
            # after a short stretch (a search started again), the next table is short too
            ahead = max(8, 2 * done)

    def _measure(self, xy, table, lo: int, hi: int, caps, set_segments) -> int:
        """Measures the positions xy, in order, on their distances `table` to the segments
        lo..hi-1; stops where the search leaves those or starts again. Returns how many it
        measured (at least one: the table is made around the search's place)."""
        for row in range(len(table)):
            x, y = float(xy[row, 0]), float(xy[row, 1])
            if not (math.isfinite(x) and math.isfinite(y)):
                self._record(math.inf, math.inf)  # no position: the search stays where it was
                continue
            a, b = self.window_of()
            if a < lo or b > hi:
                return row  # it wandered off the block's reach: the block goes on from here
            best = a + int(np.argmin(table[row, a - lo : b - lo]))
            dist = float(table[row, best - lo])
            if self._lost(best, dist, a, x, y, caps[row]):
                self.restarts += 1
                best, dist = self._refind(x, y, a, b, set_segments[row])
                self.k = self.k_max = best
                self._record(dist, caps[row])
                return row + 1  # the table is around the place the search left
            self.k = best
            self.k_max = max(self.k_max, best)
            self._record(dist, caps[row])
        return len(table)

    def _lost(self, best: int, dist: float, a: int, x: float, y: float, cap: float) -> bool:
        if dist > cap + self.RESTART_M:
            return True  # the set point is nearer: the robot has left the search's part
        # held at the back of its window while the robot goes on back over the part it came by
        return best == a and self.curve.has(a - 1) and self.curve.distance(a - 1, x, y) < dist

    def _refind(self, x: float, y: float, a: int, b: int, k_set: int | None) -> tuple[int, float]:
        """The nearest segment from the back of the search's window to `reach` ahead of its
        front, and on to just past the set point's segment where that is farther."""
        lo, hi = a, b + self.reach
        if k_set is not None:
            lo, hi = min(lo, k_set), max(hi, k_set + self.window + 1)
        lo, hi = self._clip(lo, min(hi, lo + self.curve.n))
        return self.curve.nearest(x, y, lo, hi)

    def _record(self, dist: float, cap: float) -> None:
        if dist < math.inf:
            self.excess = max(self.excess, dist - cap)
            dist = min(dist, cap)  # it holds by the triangle inequality, whatever the search
        self.total += dist
        self.worst = max(self.worst, dist)
        self.count += 1
        if self.kept is not None:
            self.kept.append(dist)


# |u_i| above u_limit by more than this counts as saturated (one Q11.20 LSB is 1e-6).
SATURATION_EPS = 1e-6


def reference_metrics(
    log_path, progress=False, on_log=None, design=None, design_unknown=None, design_of=None
) -> dict:
    """Returns the metrics dict of the run recorded in `log_path`. `design` is the robot file
    (Robot) the firmware was built with, for Theorem 1; None: design_of(the log's scenario),
    unless `design_unknown` says why there is none."""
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
            # which design, if any: not what this reference checks, so the scorer's own choice
            bound, why_not = metrics_module._theorem1(
                info, design, log.types, design_unknown, design_of=design_of
            )
            curve = path_error.curve_of(info)
            if curve is not None:
                search = StepSearch(curve, path_error.window_segments())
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
        "mean_position_error_m": math.hypot(sum_abs[0] / max(n_err, 1), sum_abs[1] / max(n_err, 1)),
        "max_position_error_m": position_error,
        # Section 6's energy, with U the command sent to the bridges (normalised, not joules).
        "energy_uRu": urU,
        # The U_H^T R U_H term of the cost of Eq. (26).
        "energy_uhRuh": uhRuh,
        "energy_electrical_J": final.energy_electrical_j if final is not None else float("nan"),
        "saturated_fraction": saturated / max(n_u, 1),
        "peak_abs_u": peak_u,
        "u_limit": info.u_limit,
        "diverged": diverged,
        "divergence_error_m": info.divergence_error_m,
        # Steps the firmware answered with its bridges off, and the union of its error bits.
        "disarmed_steps": disarmed,
        "status_errors": status_errors,
        # The link's facts: simulated seconds per second of the logger's receive clock, the one
        # figure here that depends on the machine, left out of determinism comparisons.
        "link": {
            "realtime_factor": (steps - 1) * info.control_period_s / wall if wall > 0 else 0.0
        },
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
    link = metrics["link"]
    link["foreign_messages"] = log.foreign
    link["conflicting_messages"] = log.conflicts
    link["foreign_reported_steps"] = foreign_reported
    # Messages of a run type whose body is not one message of it: no run's own process sends
    # one, so somebody else is on the bus.
    link["malformed_messages"] = log.malformed.count
    # the verdict is not the scorer's arithmetic: its one home judges both scorers' metrics
    metrics["ok"] = verdict.judge(metrics) is None
    return metrics


RELATIVE = 1e-12


def assert_same_metrics(got, want, where=""):
    """Key for key; floats within RELATIVE (NaN where the reference has NaN)."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys(), (where, got, want)
        for key in want:
            assert_same_metrics(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), (where, got, want)
        for i, (g, w) in enumerate(zip(got, want)):
            assert_same_metrics(g, w, f"{where}[{i}]")
    elif isinstance(want, float):
        assert isinstance(got, float), (where, got, want)
        if math.isnan(want):
            assert math.isnan(got), (where, got)
        else:
            assert got == pytest.approx(want, rel=RELATIVE, abs=0.0), (where, got, want)
    else:
        assert type(got) is type(want) and got == want, (where, got, want)
