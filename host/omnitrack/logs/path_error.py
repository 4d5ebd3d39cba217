"""The distance from the robot to its path: the curve X_d traces, not the moving set point.

The curve is resampled at ARC_STEP_M of arc length and taken as the polyline through the samples,
which departs from the rose's arcs by about a micrometre. The distance of each position is the
shortest to the segments within WINDOW_M of arc around the last position's closest one: a local
search, so that where the path crosses itself the distance is to the part the robot is on, and
each step costs the same. The window is fifty times what a robot at 1 m/s covers in a 1 ms step.
"""

import math

import numpy as np

from omnitrack.design import trajectories
from omnitrack.messages import protocol

ARC_STEP_M = 0.002
WINDOW_M = 0.05
DENSE_S = 0.001  # the path-time step of the samples the arc length is measured on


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

    def brute_force(self, x: float, y: float) -> float:
        """The distance to the whole curve: the reference the local search is tested against."""
        return float(self.distances([x, y], np.arange(self.n)).min())


class LocalSearch:
    """Distances to a curve along a run: each position's is the shortest to the segments within
    `window` of the last position's closest segment, and no more than `window` behind the
    farthest one reached: the robot's part of the path is where it came along, so at a cusp, where
    the path turns back along itself, the search goes on to the side that leads on instead of
    back up the one it came by. The first position's search is around the curve's start.

    The set point, where it is known, is followed along the curve too (it lies on it); a robot
    nearer to it (by RESTART_M) than to the part its search follows has left that part (a
    saturated robot cuts across a loop), and its search starts again from the set point's. So the
    distance never exceeds the set point's by more than RESTART_M.

    Positions are taken in blocks of BLOCK, whose distances to the segments the block can reach
    are computed at once; each position then takes its own window of them."""

    BLOCK = 128
    RESTART_M = 1e-4

    def __init__(self, curve: PathCurve, window: int, keep: bool = False):
        if window < 1:
            raise ValueError("the search window must hold a segment")
        self.curve, self.window = curve, window
        self.k = self.k_max = 0  # segment numbers, unwrapped on a periodic curve
        self.k_set = 0  # the set point's segment
        self.pending: list = []
        self.total, self.worst, self.count = 0.0, 0.0, 0
        self.restarts = 0  # searches started again from the set point's segment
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
        b = self.k + self.window + 1
        if not self.curve.periodic:
            a, b = max(a, 0), min(b, self.curve.n)
        return a, b

    def follow_set_point(self, x: float, y: float) -> float:
        """Moves the set point's segment to the nearest one it can reach from the last by steps
        to a neighbour that is nearer, at most `window` of them; returns the distance."""
        curve, k = self.curve, self.k_set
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
        self.k_set = k
        return d

    def _record(self, dist: float) -> None:
        self.total += dist
        self.worst = max(self.worst, dist)
        self.count += 1
        if self.kept is not None:
            self.kept.append(dist)

    def _flush(self) -> None:
        rows = np.asarray(self.pending, dtype=float).reshape(-1, 4)
        self.pending = []
        xy, setpoint = rows[:, :2], rows[:, 2:]
        known = np.isfinite(setpoint).all(axis=1)
        reach = 2 * self.window  # how far the block's windows may wander before it is redone
        j = 0
        followed = -1  # the last row whose set point has been followed
        while j < len(xy):
            lo, hi = self.k - self.window - reach, self.k + self.window + reach + 1
            if not self.curve.periodic:
                lo, hi = max(lo, 0), min(hi, self.curve.n)
            table = self.curve.distances(xy[j:], self.curve.segments(lo, hi))
            finite = np.isfinite(xy[j:]).all(axis=1)
            row = 0
            while row < len(table):
                r = j + row
                if known[r] and followed < r:
                    self.follow_set_point(*setpoint[r])
                    followed = r
                if not finite[row]:
                    self._record(math.inf)  # no position: the search stays where it was
                    row += 1
                    continue
                a, b = self.window_of()
                if a < lo or b > hi:
                    break  # it wandered off the block's reach: the block goes on from here
                best = a + int(np.argmin(table[row, a - lo : b - lo]))
                dist = float(table[row, best - lo])
                if known[r] and self.k != self.k_set:
                    x, y = xy[r]
                    if math.hypot(x - setpoint[r, 0], y - setpoint[r, 1]) < dist - self.RESTART_M:
                        self.k = self.k_max = self.k_set  # lost: go on from the set point's part
                        self.restarts += 1
                        break
                self.k = best
                self.k_max = max(self.k_max, best)
                self._record(dist)
                row += 1
            j += row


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
