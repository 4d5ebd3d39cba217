"""The distance from the robot to its path: the curve X_d traces, not the moving set point.

The curve is resampled at ARC_STEP_M of arc length and taken as the polyline through the samples,
which departs from the rose's arcs by about a micrometre. The distance of each position is the
shortest to the segments within WINDOW_M of arc around the last position's closest one: a local
search, so that where the path crosses itself the distance is to the part the robot is on, and
each step costs the same. The window is fifty times what a robot at 1 m/s covers in a 1 ms step.
The set point lies on the curve, so the robot's distance to it bounds the robot's distance to the
curve: a search that finds more has lost the robot's part, and looks for it again.
"""

import math

import numpy as np

from omnitrack.design import trajectories
from omnitrack.messages import protocol

ARC_STEP_M = 0.002
WINDOW_M = 0.05
DENSE_S = 0.001  # the path-time step of the samples the arc length is measured on
# How far ahead of its window a search that has lost its place looks (and on to the set point's
# part, where that is farther): past a cusp the robot turned short of, onto the side that leads on.
REACH_M = 1.0
# A set point farther than this from the segment it was followed to has jumped (as a restarted
# firmware's may): it is looked for on the whole curve. The firmware's are within micrometres.
ON_CURVE_M = 1e-4


class PathCurve:
    """A polyline (N, 2); periodic: the last point joins the first (the circle)."""

    def __init__(self, points, periodic: bool = False):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError("a path curve needs at least two (x, y) points")
        if not np.all(np.isfinite(pts)):
            raise ValueError("a path curve's points must be finite")
        self.periodic = periodic
        ends = np.vstack([pts, pts[:1]]) if periodic else pts
        self.a = ends[:-1]  # segment k runs from a[k] to a[k] + d[k]
        self.d = ends[1:] - ends[:-1]
        dd = np.einsum("ij,ij->i", self.d, self.d)
        self.inv_dd = np.divide(1.0, dd, out=np.zeros_like(dd), where=dd > 0)  # 0: a point
        self.n = len(self.a)
        # the same as plain floats, for the one-segment distance of a step-by-step search
        self._rows = [tuple(r) for r in np.column_stack([self.a, self.d, self.inv_dd]).tolist()]

    def has(self, k: int) -> bool:
        """Whether segment number k exists (every number does on a periodic curve)."""
        return self.periodic or 0 <= k < self.n

    def distance(self, k: int, x: float, y: float) -> float:
        """The distance of (x, y) to segment k (modulo n on a periodic curve; k must exist)."""
        ax, ay, dx, dy, inv = self._rows[k % self.n]
        px, py = x - ax, y - ay
        t = min(max((px * dx + py * dy) * inv, 0.0), 1.0)
        return math.hypot(px - t * dx, py - t * dy)

    def segments(self, lo: int, hi: int) -> np.ndarray:
        """The indices of segments lo..hi-1: modulo n on a periodic curve, else those that exist."""
        if self.periodic:
            return np.arange(lo, hi) % self.n
        return np.arange(max(lo, 0), min(hi, self.n))

    def distances(self, xy, idx) -> np.ndarray:
        """(M, L): the distance of each of M points (M, 2) to each of the segments idx."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        px = xy[:, :1] - self.a[idx, 0]
        py = xy[:, 1:] - self.a[idx, 1]
        dx, dy = self.d[idx, 0], self.d[idx, 1]
        t = np.clip((px * dx + py * dy) * self.inv_dd[idx], 0.0, 1.0)
        ex, ey = px - t * dx, py - t * dy
        return np.sqrt(ex * ex + ey * ey)

    def nearest(self, x: float, y: float, lo: int, hi: int) -> tuple[int, float]:
        """The segment of lo..hi-1 nearest (x, y), numbered as there (unwrapped on a periodic
        curve; those that exist otherwise), and its distance."""
        idx = self.segments(lo, hi)
        d = self.distances([x, y], idx)[0]
        i = int(np.argmin(d))
        return (lo + i if self.periodic else int(idx[i])), float(d[i])

    def brute_force(self, x: float, y: float) -> float:
        """The distance to the whole curve: the reference the local search is tested against."""
        return float(self.distances([x, y], np.arange(self.n)).min())


class LocalSearch:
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

    def __init__(self, curve: PathCurve, window: int, keep: bool = False):
        if window < 1:
            raise ValueError("the search window must hold a segment")
        self.curve, self.window = curve, window
        self.reach = reach_segments()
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
        if d > ON_CURVE_M and self.set_on_curve:
            k, d = self._whole_curve(k, x, y)
        self.set_on_curve = d <= ON_CURVE_M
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


def by_arc(xy, tau, corners=()) -> np.ndarray:
    """Points of the curve xy(tau) (a function of path time, (N,) -> (N, 2)) at ARC_STEP_M of arc
    length from tau[0] to tau[-1], measured on the samples at the times tau, and at the times of
    its corners (where it stops and turns: a polyline through them keeps them sharp)."""
    dense = xy(tau)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    n = max(1, int(math.ceil(cum[-1] / ARC_STEP_M)))
    at = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, tau)
    inside = [c for c in corners if tau[0] < c < tau[-1]]
    return xy(np.unique(np.concatenate([at, inside])) if inside else at)


def _span(t_end: float) -> np.ndarray:
    return np.linspace(0.0, t_end, max(2, int(math.ceil(t_end / DENSE_S)) + 1))


def _waypoint_xy(info):
    """xy(tau) of a waypoint path's segments; the path rests at its ends outside its span."""
    durations = np.asarray(info.path_duration_s[: info.path_segments], dtype=float)
    if not (np.all(np.isfinite(durations)) and np.all(durations > 0)):
        return None, 0.0
    begin = np.concatenate([[0.0], np.cumsum(durations)])
    cx = np.asarray(info.path_x[: info.path_segments], dtype=float)
    cy = np.asarray(info.path_y[: info.path_segments], dtype=float)
    if not (np.all(np.isfinite(cx)) and np.all(np.isfinite(cy))):
        return None, 0.0

    def xy(tau):
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, begin[-1])
        k = np.clip(np.searchsorted(begin, tau, side="right") - 1, 0, len(durations) - 1)
        u = (tau - begin[k]) / durations[k]
        powers = u[:, None] ** np.arange(cx.shape[1])
        return np.stack([(powers * cx[k]).sum(axis=1), (powers * cy[k]).sum(axis=1)], axis=1)

    return xy, float(begin[-1])


def curve_of(info) -> PathCurve | None:
    """The path of a bench log's bench_info_t, resampled; None for a path it does not describe."""
    kind = info.trajectory
    if kind == protocol.TRAJ_CIRCLE:
        period = protocol.CIRCLE_PERIOD_US / 1e6
        points = by_arc(lambda t: trajectories.circle(t)[0][:, :2], _span(period))
        return PathCurve(points[:-1], periodic=True)  # the last sample is the first again
    if kind in (protocol.TRAJ_ROSE, protocol.TRAJ_ASTROID):
        t0 = info.t0
        if not (math.isfinite(t0) and 0 < t0 < 1e7):
            return None
        name = "rose" if kind == protocol.TRAJ_ROSE else "astroid"
        # the astroid's cusps, sigma = pi/2, pi, 3 pi/2 (Eq. 30: sigma = 4 pi t^2 / t0^2 to t0 / 2)
        cusps = (
            (t0 / math.sqrt(8), t0 / 2, t0 * (1 - 1 / math.sqrt(8))) if name == "astroid" else ()
        )
        xy = lambda t: trajectories.evaluate(name, t, t0)[0][:, :2]  # noqa: E731
        return PathCurve(by_arc(xy, _span(t0), cusps))
    if kind == protocol.TRAJ_PATH and info.path_segments > 0:
        xy, end = _waypoint_xy(info)
        if xy is None or not end < 1e7:
            return None
        begin = np.cumsum(info.path_duration_s[: info.path_segments])[:-1]
        return PathCurve(by_arc(xy, _span(end), begin))  # a waypoint may stop the path
    return None


def window_segments() -> int:
    return int(round(WINDOW_M / ARC_STEP_M))


def reach_segments() -> int:
    return int(round(REACH_M / ARC_STEP_M))
