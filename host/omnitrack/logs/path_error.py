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
from omnitrack.logs import native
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


def _segment_distance(px, py, dx, dy, inv):
    """The distance of points to segments from their offsets (px, py) to the segments' starts
    (fresh arrays, overwritten), the segments' vectors and 1/|d|^2: the one formula of every
    table of distances here, so that each gives the same bits."""
    t = px * dx
    t += py * dy
    t *= inv
    np.clip(t, 0.0, 1.0, out=t)
    px -= t * dx
    py -= t * dy
    px *= px
    py *= py
    px += py
    return np.sqrt(px, out=px)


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
        """(M, L): the distance of each of M points (M, 2) to each of the segments idx, the
        same L for every point, or (M, L) numbers, a row of them for each point."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        px = xy[:, :1] - self.a[idx, 0]
        py = xy[:, 1:] - self.a[idx, 1]
        return _segment_distance(px, py, self.d[idx, 0], self.d[idx, 1], self.inv_dd[idx])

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

    Each position's search depends on the last one's: a chain. Positions are taken in blocks of
    BLOCK, and each chain is solved for a whole block at once as a fixed point: every position is
    searched from a guess of its predecessor's state, the guesses are replaced by the results,
    and the positions whose predecessor changed are searched again, until nothing changes. The
    fixed point is unique, since the first position's search depends on no guess, the second's
    then on none, and so on: it is the position-by-position search. The robot's guess is the set
    point's segment: the search converges in two or three rounds."""

    BLOCK = 4096
    RESTART_M = 1e-9  # more than the bound's own rounding: the search has lost its part
    BAND = 4  # segments either side of a window kept in the block's table of distances
    ROUNDS = 4  # rounds for a whole block; then position by position where guesses still move
    GUESS_EVERY = 64  # positions between two of the guess's coarse search
    STRETCH = 128  # positions ahead of a table of their own, in the position-by-position search

    def __init__(self, curve: PathCurve, window: int, keep: bool = False):
        if window < 1:
            raise ValueError("the search window must hold a segment")
        self.curve, self.window = curve, window
        self.reach = reach_segments()
        self.k = self.k_max = 0  # segment numbers, unwrapped on a periodic curve
        self.k_set: int | None = None  # the set point's segment, once one is known
        self.set_on_curve = True  # off it, a set point is looked for again once it is back
        self.pending: list = []
        self.distances_kept: list[np.ndarray] = []  # each block's distances, recorded
        self.restarts = 0  # searches started again between their part and the set point's
        self.excess = -math.inf  # the most a distance the search found exceeded its bound
        self.kept: list | None = [] if keep else None  # keep: each position's distance
        c = curve
        self._seg = (c.a[:, 0], c.a[:, 1], c.d[:, 0], c.d[:, 1], c.inv_dd)
        self._native_curve = None  # the compiled search's view of the curve, once made

    def add(self, x: float, y: float, xd: float = math.nan, yd: float = math.nan) -> None:
        """The robot's position, and the set point's where it is known (else NaN)."""
        self.pending.append((x, y, xd, yd))
        if len(self.pending) >= self.BLOCK:
            self._flush()

    def add_rows(self, rows) -> None:
        """Many positions at once, in order: rows (x, y, xd, yd), as add takes them."""
        rows = np.asarray(rows, dtype=float).reshape(-1, 4)
        self._flush()
        for lo in range(0, len(rows), self.BLOCK):
            self._take(rows[lo : lo + self.BLOCK])

    def result(self) -> tuple[float, float, int]:
        """(sum, max, count) of the distances of every position added: the sum correctly
        rounded, so that it is the same however the positions came in blocks."""
        self._flush()
        d = np.concatenate(self.distances_kept) if self.distances_kept else np.zeros(0)
        worst = float(np.max(d[~np.isnan(d)], initial=0.0))
        total = native.exact_sum(d)
        return (math.fsum(d.tolist()) if total is None else total), worst, len(d)

    def window_of(self) -> tuple[int, int]:
        """The segment numbers [a, b) the next position is searched in."""
        a = max(self.k - self.window, self.k_max - self.window)
        return self._clip(a, self.k + self.window + 1)

    def follow_set_point(self, x: float, y: float) -> float:
        """Moves the set point's segment to the nearest one it can reach from the last by steps
        to a neighbour that is nearer, at most `window` of them (a set point moves on by less
        than a segment a step); one left off the curve by that (a set point that jumped, as a
        restarted firmware's may) is looked for on the whole curve. Returns the distance."""
        caps, _, _ = self._bounds(np.array([[x, y, x, y]], dtype=float))
        return float(caps[0])  # the distance to itself is 0: the bound is the set point's own

    # -- one block

    def _flush(self) -> None:
        if self.pending:
            rows = np.asarray(self.pending, dtype=float).reshape(-1, 4)
            self.pending = []
            self._take(rows)

    def _take(self, rows: np.ndarray) -> None:
        dist = self._compiled(rows)
        if dist is None:
            caps, k_set, has_set = self._bounds(rows)
            dist = self._measure(rows[:, 0].copy(), rows[:, 1].copy(), caps, k_set, has_set)
        self.distances_kept.append(dist)
        if self.kept is not None:
            self.kept.extend(dist.tolist())

    def _compiled(self, rows: np.ndarray):
        """The block's distances by the compiled search (the chain in order, with the same
        arithmetic), its state carried in and out; None where the build has not made it."""
        if native.library() is None:
            return None
        if self._native_curve is None:
            c = self.curve
            self._native_curve = native.curve_of(c.a, c.d, c.inv_dd, c.periodic)
        s = native.Search(
            self.window, self.reach, ON_CURVE_M, self.RESTART_M, self.k, self.k_max,
            0 if self.k_set is None else self.k_set, self.k_set is not None,
            self.set_on_curve, self.restarts, self.excess,
        )  # fmt: skip
        dist = native.path_search(self._native_curve, s, rows)
        self.k, self.k_max, self.restarts, self.excess = s.k, s.k_max, s.restarts, s.excess
        self.k_set = s.k_set if s.has_k_set else None
        self.set_on_curve = bool(s.set_on_curve)
        return dist

    def _existing(self, k: np.ndarray) -> np.ndarray:
        """Segment numbers k with those that do not exist replaced by one that does."""
        return k if self.curve.periodic else np.clip(k, 0, self.curve.n - 1)

    def _has(self, k: np.ndarray) -> np.ndarray:
        if self.curve.periodic:
            return np.ones(k.shape, dtype=bool)
        return (k >= 0) & (k < self.curve.n)

    def _point_distance(self, k, x, y) -> np.ndarray:
        """PathCurve.distance of each (x, y) to its segment k (which must exist)."""
        k = k % self.curve.n if self.curve.periodic else k
        ax, ay, dx, dy, inv = (c[k] for c in self._seg)
        px, py = x - ax, y - ay
        t = np.minimum(np.maximum((px * dx + py * dy) * inv, 0.0), 1.0)
        return np.hypot(px - t * dx, py - t * dy)

    def _table(self, x, y, k) -> np.ndarray:
        """PathCurve.distances of each (x, y) to the segments k (a row of numbers each)."""
        k = k % self.curve.n if self.curve.periodic else k
        return self.curve.distances(np.column_stack([x, y]), k)

    def _band_table(self, x, y, first, width: int) -> np.ndarray:
        """The distances of each (x, y) to `width` segments from its `first` on: each row's a run
        of consecutive segments, gathered as rows of sliding windows; inf for one that does not
        exist (before the start or past the end of a curve that is not periodic)."""
        n = self.curve.n
        pad = width
        if self.curve.periodic:
            start = first % n
            wrap = np.arange(-pad, n + pad) % n
            cols = [c[wrap] for c in self._seg]
        else:
            start = np.clip(first, -pad, n)
            cols = [np.concatenate([np.zeros(pad), c, np.zeros(pad)]) for c in self._seg]
        views = [np.lib.stride_tricks.sliding_window_view(c, width) for c in cols]
        ax, ay, dx, dy, inv = (v[start + pad] for v in views)
        table = _segment_distance(x[:, None] - ax, y[:, None] - ay, dx, dy, inv)
        if not self.curve.periodic:
            seg = first[:, None] + np.arange(width)
            table[(seg < 0) | (seg >= n)] = math.inf
        return table

    def _climb(self, k: np.ndarray, x: np.ndarray, y: np.ndarray):
        """The set point's step-by-step climb of follow_set_point, from segments k."""
        k = k.copy()
        d = self._point_distance(k, x, y)
        moving = np.arange(len(k))
        for _ in range(self.window):
            if not len(moving):
                break
            km = k[moving]
            moved = np.zeros(len(moving), dtype=bool)
            for step in (1, -1):
                nk = km + step
                try_ = ~moved & self._has(nk)
                dn = np.full(len(km), math.inf)
                dn[try_] = self._point_distance(nk[try_], x[moving][try_], y[moving][try_])
                better = try_ & (dn < d[moving])
                k[moving[better]] = nk[better]
                d[moving[better]] = dn[better]
                moved |= better
                # a neighbour tried and not nearer: the other is tried only if this one is not
            moving = moving[moved]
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

    def _bounds(self, rows: np.ndarray):
        """Per row (x, y, xd, yd): the bound its set point puts on its distance to the polyline,
        the distance to the set point and on from there to the set point's segment (inf where
        the set point is not known); that segment after the row, and whether there is one yet."""
        caps = np.full(len(rows), math.inf)
        known = np.flatnonzero(np.isfinite(rows[:, 2]) & np.isfinite(rows[:, 3]))
        xd, yd = rows[known, 2], rows[known, 3]
        before = self.k_set
        k0, on0 = (0 if before is None else before), self.set_on_curve
        # the chain (segment, on the curve) of the known set points, solved as a fixed point
        m = len(known)
        # the guess: a set point moves along the curve, by its steps' length of arc
        moved = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xd), np.diff(yd)))])
        moved = np.nan_to_num(moved, nan=0.0, posinf=0.0, neginf=0.0)
        guess_k = k0 + np.minimum(np.round(moved / ARC_STEP_M), self.curve.n).astype(np.int64)
        if not self.curve.periodic:
            guess_k = np.clip(guess_k, 0, self.curve.n - 1)
        guess_on = np.full(m, on0)
        found = np.zeros(m)
        dirty = np.arange(m)
        rounds = 0
        while len(dirty):
            rounds += 1
            # after ROUNDS for the whole block, one at a time: a round would correct one a round
            now, later = (dirty, dirty[:0]) if rounds <= self.ROUNDS else (dirty[:1], dirty[1:])
            prev = np.maximum(now - 1, 0)
            prev_k = np.where(now > 0, guess_k[prev], k0)
            prev_on = np.where(now > 0, guess_on[prev], on0)
            k, d = self._climb(prev_k, xd[now], yd[now])
            for j in np.flatnonzero((d > ON_CURVE_M) & prev_on).tolist():
                r = int(now[j])
                k[j], d[j] = self._whole_curve(int(k[j]), float(xd[r]), float(yd[r]))
            on = d <= ON_CURVE_M
            found[now] = d
            changed = (k != guess_k[now]) | (on != guess_on[now])
            guess_k[now], guess_on[now] = k, on
            after = now[changed] + 1
            dirty = np.union1d(after[after < m], later)
        if m:
            caps[known] = np.hypot(rows[known, 0] - xd, rows[known, 1] - yd) + found
            self.k_set, self.set_on_curve = int(guess_k[-1]), bool(guess_on[-1])
        # each row's set point segment: the last known one's up to it, carried forward
        last = np.full(len(rows), -1, dtype=np.int64)
        last[known] = np.arange(m)
        last = np.maximum.accumulate(last) if len(rows) else last
        has_set = (last >= 0) | (before is not None)
        k_set = np.where(last >= 0, guess_k[np.maximum(last, 0)] if m else 0, k0)
        return caps, k_set, has_set

    def _running_max(self, k: np.ndarray, lost: np.ndarray, k_max0: int) -> np.ndarray:
        """k_max after each row: the farthest reached, started again where the search was. One
        cumulative maximum over all rows: each restart's part is lifted above all before it."""
        if not len(k):
            return k.copy()
        part = np.cumsum(lost)
        low = int(k.min())
        lift = np.int64(int(k.max()) - low + 1)
        out = np.maximum.accumulate(part * lift + (k - low)) - part * lift + low
        first = part == 0  # before any restart: from the farthest of the blocks before
        out[first] = np.maximum(out[first], k_max0)
        return out

    def _measure(self, x, y, caps, k_set, has_set) -> np.ndarray:
        """The distance recorded for each position of a block, in order (inf for a position
        that is not finite: the search stays where it was)."""
        out = np.full(len(x), math.inf)
        rows = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
        m = len(rows)
        if m == 0:
            return out
        xs, ys, cs = x[rows], y[rows], caps[rows]
        ks, hs = k_set[rows], has_set[rows]
        w = self.window
        k0, k_max0 = self.k, self.k_max
        prop = self._guess(xs, ys, k0)
        table = self._band_table(xs, ys, prop - (w + self.BAND), 2 * (w + self.BAND) + 1)
        guess_k, guess_lost = prop.copy(), np.zeros(m, dtype=bool)
        dist = np.zeros(m)
        k_max = self._running_max(guess_k, guess_lost, k_max0)
        dirty = np.arange(m)
        for _ in range(self.ROUNDS):
            if not len(dirty):
                break
            prev = np.maximum(dirty - 1, 0)
            prev_k = np.where(dirty > 0, guess_k[prev], k0)
            prev_max = np.where(dirty > 0, k_max[prev], k_max0)
            k, d, lost = self._search(dirty, prev_k, prev_max, xs, ys, cs, prop, table)
            dist[dirty] = d
            old_k, old_max = guess_k.copy(), k_max
            guess_k[dirty], guess_lost[dirty] = k, lost
            k_max = self._running_max(guess_k, guess_lost, k_max0)
            dirty = np.flatnonzero((guess_k != old_k) | (k_max != old_max)) + 1
            dirty = dirty[dirty < m]
        need = guess_lost.copy()  # every restart, searched again position by position
        need[dirty] = True
        if need.any():
            args = (xs, ys, cs, ks, hs, prop, table)
            self._sweep(need, guess_k, guess_lost, k_max, dist, k0, k_max0, *args)
        self.restarts += int(guess_lost.sum())
        self.k, self.k_max = int(guess_k[-1]), int(k_max[-1])
        finite = dist < math.inf
        gap = (dist - cs)[finite]
        gap = gap[~np.isnan(gap)]
        if len(gap):
            self.excess = max(self.excess, float(gap.max()))
        # it holds by the triangle inequality, whatever the search
        out[rows] = np.where(finite & (cs < dist), cs, dist)
        return out

    def _guess(self, xs, ys, k0: int) -> np.ndarray:
        """A guess of each position's segment: a coarse search of its own along every
        GUESS_EVERY-th position, each the nearest segment within 4 windows of the last one's,
        and between them, interpolated."""
        w, curve = self.window, self.curve
        at = np.arange(0, len(xs), self.GUESS_EVERY)
        coarse = np.empty(len(at), dtype=np.int64)
        k = k0
        for i, r in enumerate(at.tolist()):
            lo, hi = self._clip(k - 4 * w, k + 4 * w + 1)
            d = self._table(xs[r : r + 1], ys[r : r + 1], np.arange(lo, hi)[None, :])[0]
            if np.isfinite(d).any():
                k = lo + int(np.nanargmin(d))
            coarse[i] = k
        guess = np.round(np.interp(np.arange(len(xs)), at, coarse)).astype(np.int64)
        return guess if curve.periodic else np.clip(guess, 0, curve.n - 1)

    def _sweep(
        self, need, guess_k, guess_lost, k_max, dist, k0, k_max0, xs, ys, cs, ks, hs, prop, table
    ):
        """The search position by position from each one still to be searched again, on until a
        position's state is its guess and the next agrees with it: where the guesses were far
        off (a robot far behind its set point), rounds would correct them one a round."""
        m, w, curve = len(guess_k), self.window, self.curve
        lo_of = prop - (w + self.BAND)
        width = table.shape[1]
        # a table of its own for the stretch ahead, where the block's is around guesses far off
        near = (0, 0, 0, np.zeros((0, 0)))  # rows [r0, r1), segments from s0
        todo = np.flatnonzero(need)
        while len(todo):
            r = int(todo[0])
            while r < m:
                pk = int(guess_k[r - 1]) if r else k0
                pm = int(k_max[r - 1]) if r else k_max0
                a, b = self._clip(max(pk - w, pm - w), pk + w + 1)
                x, y = float(xs[r]), float(ys[r])
                lo = int(lo_of[r])
                r0, r1, s0, own = near
                if a - lo >= 0 and b - lo <= width:
                    part = table[r, a - lo : b - lo]
                elif not (r0 <= r < r1 and a >= s0 and b <= s0 + own.shape[1]):
                    r0, r1, s0 = r, min(r + self.STRETCH, m), a - 2 * w
                    segs = s0 + np.arange(b - a + 4 * w)
                    own = self._table(xs[r0:r1], ys[r0:r1], self._existing(segs)[None, :])
                    own[:, ~self._has(segs)] = math.inf
                    near = (r0, r1, s0, own)
                    part = own[r - r0, a - s0 : b - s0]
                else:
                    part = own[r - r0, a - s0 : b - s0]
                j = int(np.argmin(part))
                best, d = a + j, float(part[j])
                lost = d > float(cs[r]) + self.RESTART_M
                if not lost and best == a and curve.has(a - 1):
                    lost = curve.distance(a - 1, x, y) < d
                if lost:
                    best, d = self._refind(x, y, a, b, int(ks[r]) if hs[r] else None)
                km = best if lost else max(pm, best)
                changed = best != guess_k[r] or km != k_max[r] or lost != guess_lost[r]
                guess_k[r], guess_lost[r], k_max[r], dist[r] = best, lost, km, d
                need[r] = False
                r += 1
                if r < m and changed:
                    need[r] = True
                if r >= m or not need[r]:
                    break
            todo = np.flatnonzero(need)

    def _search(self, which, prev_k, prev_max, xs, ys, cs, prop, table):
        """The search of the positions `which` from the states before them: (segment, distance,
        whether it had lost its part and started again)."""
        w = self.window
        a = np.maximum(prev_k - w, prev_max - w)
        b = prev_k + w + 1
        if not self.curve.periodic:
            a, b = np.maximum(a, 0), np.minimum(b, self.curve.n)
        lo = prop[which] - (w + self.BAND)
        off_a, off_b = a - lo, b - lo
        inside = (off_a >= 0) & (off_b <= table.shape[1])
        best = np.empty(len(which), dtype=np.int64)
        dist = np.empty(len(which))
        cols = np.arange(table.shape[1])
        i = np.flatnonzero(inside)
        if len(i):
            rows = table[which[i]]
            window = (cols >= off_a[i, None]) & (cols < off_b[i, None])
            part = np.where(window, rows, math.inf)
            j = np.argmin(part, axis=1)
            dist[i] = part[np.arange(len(i)), j]
            best[i] = lo[i] + np.where(dist[i] == math.inf, off_a[i], j)
        o = np.flatnonzero(~inside)  # a window the table does not hold: its own distances
        if len(o):
            seg = a[o, None] + np.arange(2 * w + 1)
            valid = seg < b[o, None]
            part = self._table(xs[which[o]], ys[which[o]], np.where(valid, seg, a[o, None]))
            part[~valid] = math.inf
            j = np.argmin(part, axis=1)
            dist[o] = part[np.arange(len(o)), j]
            best[o] = a[o] + np.where(dist[o] == math.inf, 0, j)
        # A guessed state can leave a window empty (its farthest far ahead of where it is): that
        # position is searched again once its predecessor's state is known. No true state does.
        empty = a >= b
        best[empty], dist[empty] = prev_k[empty], math.inf
        lost = (dist > cs[which] + self.RESTART_M) & ~empty
        curve = self.curve
        for r in np.flatnonzero(~lost & (best == a) & self._has(a - 1)).tolist():
            # held at the back of its window while the robot goes back over the part it came by
            q = int(which[r])
            lost[r] = curve.distance(int(a[r]) - 1, float(xs[q]), float(ys[q])) < dist[r]
        # A search that lost its part starts again from where it was: left to the search
        # position by position (_sweep), which knows that place for sure, not only a guess of it.
        best[lost] = prev_k[lost]
        return best, dist, lost

    def _refind(self, x: float, y: float, a: int, b: int, k_set: int | None) -> tuple[int, float]:
        """The nearest segment from the back of the search's window to `reach` ahead of its
        front, and on to just past the set point's segment where that is farther."""
        lo, hi = a, b + self.reach
        if k_set is not None:
            lo, hi = min(lo, k_set), max(hi, k_set + self.window + 1)
        lo, hi = self._clip(lo, min(hi, lo + self.curve.n))
        return self.curve.nearest(x, y, lo, hi)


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
        points = by_arc(lambda t: trajectories.positions("circle", t, None), _span(period))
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
        xy = lambda t: trajectories.positions(name, t, t0)  # noqa: E731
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
