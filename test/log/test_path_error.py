"""The distance to the path curve (omnitrack.logs.path_error): the local search against a
brute-force search over a dense sampling of the exact curve, refined to its minimum, on synthetic
runs along the circle, the astroid, the rose and a waypoint path; the branch it follows where the
rose crosses itself and where the astroid turns back at a cusp, a robot that turns short of a
cusp and one that cuts across loops, bounded by the set point's distance; the set point followed
through a jump; and the block evaluation against the plain search, position by position."""

import math
import types

import numpy as np
import pytest
import scipy.optimize

from omnitrack.design import trajectories, waypoints
from omnitrack.logs import path_error
from omnitrack.messages import protocol

ROSE_T0 = 150.0
ON_CURVE = 1e-5  # how far the exact curve is from its polyline: a few micrometres at a cusp
DOOR_WAYPOINTS = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [4.0, 1.0, 0.5, 0.0, 0.4, 0.0, 0.0],
    [8.0, 2.0, 0.5, 0.0, 0.0, 0.0, 0.0],
    [14.0, 2.5, 2.0, 1.0, 0.0, 0.3, 0.0],
]


def _info(kind, t0=0.0, segments=()):
    return types.SimpleNamespace(
        trajectory=kind,
        t0=t0,
        path_segments=len(segments),
        path_duration_s=[s.duration_s for s in segments],
        path_x=[list(s.coeff[0]) for s in segments],
        path_y=[list(s.coeff[1]) for s in segments],
    )


def _exact(name):
    """(info, xy(tau), tau span, periodic) of each path, from the double-precision trajectories."""
    if name == "circle":
        period = protocol.CIRCLE_PERIOD_US / 1e6
        return (
            _info(protocol.TRAJ_CIRCLE),
            lambda t: trajectories.circle(np.atleast_1d(t))[0][:, :2],
            period,
            True,
        )
    if name in ("rose", "astroid"):
        code = protocol.TRAJ_ROSE if name == "rose" else protocol.TRAJ_ASTROID
        return (
            _info(code, ROSE_T0),
            lambda t: trajectories.evaluate(name, np.atleast_1d(t), ROSE_T0)[0][:, :2],
            ROSE_T0,
            False,
        )
    path = waypoints.build(DOOR_WAYPOINTS)
    return (
        _info(protocol.TRAJ_PATH, segments=path.segments),
        lambda t: path.evaluate(np.atleast_1d(t))[0][:, :2],
        DOOR_WAYPOINTS[-1][0],
        False,
    )


def _run(xy, span, periodic, seed, offset=0.03):
    """A robot's run along the path: its progress at 0.3 to 1.2 times the path's rate, a smooth
    sideways offset of up to `offset` m and 1 mm of noise; a position per 5 ms of path time."""
    rng = np.random.default_rng(seed)
    n = int(span / 0.005 * (1.5 if periodic else 1.0))
    rate = 0.75 + 0.45 * np.sin(np.linspace(0, 7, n) + rng.uniform(0, 6))
    tau = np.cumsum(rate) * span / rate.sum() * (0.999 if not periodic else 1.5)
    tau = tau % span if periodic else np.clip(tau, 0.0, span)
    h = 1e-4
    p, q = xy(tau), xy(np.clip(tau + h, 0.0, span) if not periodic else tau + h)
    tangent = q - p
    norm = np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.where(
        norm > 0, np.stack([-tangent[:, 1], tangent[:, 0]], axis=1) / np.maximum(norm, 1e-300), 0
    )
    side = offset * np.sin(np.linspace(0, 23, n) + rng.uniform(0, 6))
    pos = p + normal * side[:, None] + rng.normal(0.0, 1e-3, size=p.shape)
    return tau, pos


def _refined(xy, span, periodic, x, y, around, width):
    """The exact distance to the curve for tau within `width` of `around`: a dense scan, then a
    bounded scalar minimisation on the exact curve."""
    lo, hi = around - width, around + width
    if not periodic:
        lo, hi = max(lo, 0.0), min(hi, span)
    grid = np.linspace(lo, hi, 4001)
    pts = xy(grid % span if periodic else grid)
    d2 = (pts[:, 0] - x) ** 2 + (pts[:, 1] - y) ** 2
    k = int(np.argmin(d2))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]

    def f(t):
        t = t % span if periodic else min(max(t, 0.0), span)
        c = xy(t)[0]
        return (c[0] - x) ** 2 + (c[1] - y) ** 2

    res = scipy.optimize.minimize_scalar(
        f, bounds=(a, b), method="bounded", options={"xatol": 1e-9}
    )
    return math.sqrt(min(res.fun, d2[k]))


def _local(info, pos, setpoint=None):
    search = path_error.LocalSearch(
        path_error.curve_of(info), path_error.window_segments(), keep=True
    )
    for k, (x, y) in enumerate(pos):
        if setpoint is None:
            search.add(float(x), float(y))
        else:
            search.add(float(x), float(y), *map(float, setpoint[k]))
    search.result()
    return np.array(search.kept), search


@pytest.mark.parametrize("name", ["circle", "astroid", "rose", "waypoints"])
def test_local_search_agrees_with_the_brute_force_distance(name):
    """Where the nearest point of the whole curve is the robot's own part of it (within 10 cm of
    arc of where it runs), the local search finds it, to the micrometres a 2 mm chord departs
    from the curve; elsewhere (the rose's crossings, a waypoint where the path turns back) it
    gives the distance to its own part, never less than the nearest. Within 0.3 m of the
    astroid's cusps, where the path turns back along itself and its two sides run a few
    centimetres apart, either side is the robot's: those positions are checked for the bound only
    (test_a_cusp_is_passed_along_the_side_that_leads_on follows one through)."""
    info, xy, span, periodic = _exact(name)
    tau, pos = _run(xy, span, periodic, seed=len(name))
    local = _local(info, pos)[0]
    grid = np.linspace(0.0, span, 200_001)
    dense = xy(grid)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    cusps = (
        [ROSE_T0 * f for f in (0.0, 8**-0.5, 0.5, 1 - 8**-0.5, 1.0)] if name == "astroid" else []
    )
    at_cusp = [float(np.interp(c, grid, arc)) for c in cusps]
    own_part = 0
    checked = range(0, len(pos), len(pos) // 300)
    for k in checked:
        x, y = pos[k]
        # brute force: the whole curve, densely, then the exact minimum around the best sample
        i = int(np.argmin((dense[:, 0] - x) ** 2 + (dense[:, 1] - y) ** 2))
        brute = _refined(xy, span, periodic, x, y, grid[i], 2 * (grid[1] - grid[0]))
        assert local[k] >= brute - 1e-5, (k, local[k], brute)
        apart = abs(arc[i] - np.interp(tau[k], grid, arc))
        if periodic:
            apart = min(apart, arc[-1] - apart)
        here = float(np.interp(tau[k], grid, arc))
        if apart < 0.1 and all(abs(here - c) > 0.3 for c in at_cusp):
            assert local[k] == pytest.approx(brute, abs=1e-5), (k, local[k], brute)
            own_part += 1
    # the runs keep to their part of the path almost everywhere
    # the runs keep to their part of the path almost everywhere (the astroid's dwells at its
    # cusps, where sigma is slow, take more than half of its run)
    share = {"circle": 1.0, "astroid": 0.4}.get(name, 0.9)
    assert own_part >= len(checked) * share


def test_a_self_crossing_path_is_followed_along_the_robot_s_branch():
    """The rose crosses itself: a robot that runs along one branch through a crossing is measured
    against that branch, where a global search would jump to the other one."""
    info, xy, span, periodic = _exact("rose")
    tau, pos = _run(xy, span, periodic, seed=3, offset=0.08)
    local = _local(info, pos)[0]
    dense = path_error.PathCurve(xy(np.linspace(0.0, span, 100_001)), periodic=False)
    jumped = 0  # positions whose nearest part of the curve is another branch
    for k in range(0, len(pos), 25):
        x, y = pos[k]
        own = _refined(xy, span, periodic, x, y, tau[k], 2.0)
        assert local[k] == pytest.approx(own, abs=1e-5)
        jumped += dense.brute_force(x, y) < own - 1e-3
    assert jumped > 0  # the run does pass where the nearest part is another branch


def test_a_cusp_is_passed_along_the_side_that_leads_on():
    """The astroid turns back at its cusps: 3 cm off it, a robot that comes along one side and
    leaves along the other is measured against the side it is on, before and after the cusp,
    though the side it came by stays as near for tens of centimetres."""
    info, xy, span, periodic = _exact("astroid")
    tau, pos = _run(xy, span, periodic, seed=12)
    local = _local(info, pos)[0]
    cusp = ROSE_T0 * (1 - 8**-0.5)  # sigma = 3 pi / 2, at (0, -4)
    tip = xy(cusp)[0]
    checked = 0
    for k in np.flatnonzero(np.abs(tau - cusp) < 10.0)[::10]:
        x, y = pos[k]
        if np.linalg.norm(xy(tau[k])[0] - tip) < 0.1:
            continue  # at the tip itself either side is the robot's
        after = tau[k] > cusp
        part = (cusp, cusp + 20.0) if after else (cusp - 20.0, cusp)
        own = _refined(xy, span, periodic, x, y, sum(part) / 2, 10.0)
        assert local[k] == pytest.approx(own, abs=1e-5), (k, tau[k], local[k], own)
        checked += 1
    assert checked > 50


def _rose_chords(xy, span):
    """(robot, set point): the robot runs straight from the start to points the set point
    reached 20 s before, each leg 20 s long: chords across the rose's loops."""
    setpoint = xy(np.arange(0.0, span, 0.005))
    legs = setpoint[:: int(20.0 / 0.005)]
    pos = np.vstack(
        [np.linspace(a, b, int(20.0 / 0.005), endpoint=False) for a, b in zip(legs[:-1], legs[1:])]
    )
    setpoint = setpoint[int(20.0 / 0.005) :]
    return pos[: len(setpoint)], setpoint


def test_a_robot_that_cuts_across_is_measured_from_the_set_point_s_part():
    """A saturated robot falls behind and cuts across the rose's loops: its search, left on the
    part it came along, starts again from the set point's part once the robot is nearer the set
    point. The distance then never exceeds the set point's, and never falls below the whole
    curve's."""
    info, xy, span, _ = _exact("rose")
    pos, setpoint = _rose_chords(xy, span)
    local, search = _local(info, pos, setpoint)
    alone = _local(info, pos)[0]
    gap = np.linalg.norm(pos - setpoint, axis=1)
    assert np.all(local <= gap + ON_CURVE)
    assert search.restarts > 0 and search.excess <= path_error.LocalSearch.RESTART_M
    assert np.max(alone - gap) > 0.3  # without the set point the search stays behind
    dense = path_error.PathCurve(xy(np.linspace(0.0, span, 100_001)))
    for k in range(0, len(pos), 97):
        assert local[k] >= dense.brute_force(*pos[k]) - 1e-5


def _turning_short(lag_s=2.0, short_m=0.15):
    """The astroid's exact curve and a run up to 25 s past its cusp at (0, -4): the set point on
    the curve, the robot `lag_s` of path time behind it, along the side it comes by to `short_m`
    of arc before the tip, then straight across to `short_m` past it and along the side that
    leads on; 1 mm of noise. Returns (info, xy, set point, robot, the robot's progress and its
    arc from the tip: negative before it)."""
    info, xy, span, _ = _exact("astroid")
    cusp = ROSE_T0 * (1 - 8**-0.5)
    grid = np.linspace(cusp - 20.0, cusp + 20.0, 400_001)
    dense = xy(grid)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    arc -= np.interp(cusp, grid, arc)
    t_in, t_out = np.interp([-short_m, short_m], arc, grid)
    tau = np.arange(0.0, cusp + 25.0, 0.005)
    progress = np.clip(tau - lag_s, 0.0, None)
    pos = xy(progress)
    across = (progress > t_in) & (progress < t_out)
    share = ((progress[across] - t_in) / (t_out - t_in))[:, None]
    pos[across] = (1 - share) * xy(t_in)[0] + share * xy(t_out)[0]
    pos += np.random.default_rng(5).normal(0.0, 1e-3, size=pos.shape)
    own_arc = np.interp(progress, grid, arc, left=-np.inf)
    return info, xy, xy(tau), pos, progress, own_arc


@pytest.mark.parametrize("with_set_point", [True, False])
def test_a_robot_that_turns_short_of_a_cusp_is_measured_along_the_side_that_leads_on(
    with_set_point,
):
    """A robot that cuts across 15 cm before a cusp's tip leaves along the other side while the
    side it came by stays a few centimetres away: the search, about to follow that side
    backwards, looks ahead (to the set point's part, or REACH_M) and goes on along the side that
    leads on. Off the cusp the distance is the exact one to the robot's own side; everywhere it
    is at most the set point's and at least the whole curve's."""
    info, xy, setpoint, pos, progress, own_arc = _turning_short()
    local, search = _local(info, pos, setpoint if with_set_point else None)
    assert search.restarts > 0
    dense = path_error.PathCurve(xy(np.linspace(0.0, ROSE_T0, 300_001)))
    gap = np.linalg.norm(pos - setpoint, axis=1)
    if with_set_point:
        assert np.all(local <= gap + ON_CURVE)
    checked = 0
    for k in np.flatnonzero(np.isfinite(own_arc))[::40]:
        x, y = pos[k]
        assert local[k] >= dense.brute_force(x, y) - 1e-5
        if abs(own_arc[k]) < 0.3:
            continue  # by the tip, and across: either side is the robot's
        own = _refined(xy, ROSE_T0, False, x, y, progress[k], 1.0)
        assert local[k] == pytest.approx(own, abs=1e-5), (k, own_arc[k], local[k], own)
        checked += own_arc[k] > 0
    assert checked > 20


def test_the_set_point_is_found_again_after_a_jump():
    """A set point that jumps back along the path (as a restarted firmware's may) is looked for
    on the whole curve, and followed on from there; on the circle, numbered next to where it was
    (back by 3/8 of a turn, not on by 5/8)."""
    for name, before in (("rose", 40.0), ("circle", 20.0)):
        info, xy, span, _ = _exact(name)
        t = np.concatenate([np.arange(0.0, before, 0.001), np.arange(5.0, 15.0, 0.001)])
        search = path_error.LocalSearch(path_error.curve_of(info), path_error.window_segments())
        gaps = [search.follow_set_point(x, y) for x, y in xy(t)]
        assert max(gaps) < ON_CURVE
        k_set = search.k_set
        assert k_set is not None and 0 < k_set < search.curve.n / 2
        assert search.curve.distance(k_set, *xy(t[-1:])[0]) < ON_CURVE


def test_blocks_give_the_search_position_by_position_through_a_restart():
    info, xy, setpoint, pos, progress, own_arc = _turning_short()
    pos[4321] = [math.nan, 0.0]
    setpoint[999] = [math.nan, math.nan]

    class OneByOne(path_error.LocalSearch):
        BLOCK = 1

    runs = []
    for cls in (path_error.LocalSearch, OneByOne):
        search = cls(path_error.curve_of(info), path_error.window_segments(), keep=True)
        for (x, y), (xd, yd) in zip(pos, setpoint):
            search.add(x, y, xd, yd)
        runs.append((search.result(), search.kept, search.restarts))
    assert runs[0] == runs[1] and runs[0][2] > 0


def test_blocks_give_the_plain_search_position_by_position():
    info, xy, span, periodic = _exact("circle")
    _, pos = _run(xy, span, periodic, seed=9, offset=0.2)
    pos[1234] = [math.nan, 0.0]
    curve = path_error.curve_of(info)
    w = path_error.window_segments()
    k = k_max = 0
    plain = []
    for x, y in pos:
        if not math.isfinite(x + y):
            plain.append(math.inf)
            continue
        lo = max(k - w, k_max - w)
        d = curve.distances([x, y], curve.segments(lo, k + w + 1))[0]
        k = lo + int(np.argmin(d))
        k_max = max(k, k_max)
        plain.append(float(d.min()))
    local = _local(info, pos)[0]
    assert list(local) == plain
    assert k_max > 1.4 * curve.n  # unwrapped: the run went round once and on
    search = path_error.LocalSearch(curve, w)
    for x, y in pos:
        search.add(x, y)
    total, worst, count = search.result()
    assert count == len(pos) and worst == math.inf


def test_the_curve_of_each_path_is_its_trajectory():
    for name in ("circle", "astroid", "rose", "waypoints"):
        info, xy, span, _ = _exact(name)
        curve = path_error.curve_of(info)
        t = np.linspace(0.0, span, 777)
        for x, y in xy(t):
            assert curve.brute_force(x, y) < 1e-5
    assert path_error.curve_of(_info(protocol.TRAJ_ROSE, t0=math.nan)) is None
    assert path_error.curve_of(_info(protocol.TRAJ_PATH)) is None
    assert path_error.curve_of(_info(99)) is None
    with pytest.raises(ValueError):
        path_error.PathCurve([[0.0, 0.0]])
    with pytest.raises(ValueError):
        path_error.PathCurve([[0.0, 0.0], [math.inf, 1.0]])


def _searched(info, pos, setpoint, compiled: bool):
    """Every recorded distance and the state after the run, by the compiled search or numpy's."""
    from omnitrack.logs import native

    library = native.library
    try:
        if not compiled:
            native.library = lambda: None
        search = path_error.LocalSearch(
            path_error.curve_of(info), path_error.window_segments(), keep=True
        )
        rows = (
            np.column_stack([pos, setpoint])
            if setpoint is not None
            else np.column_stack([pos, np.full_like(pos, math.nan)])
        )
        search.add_rows(rows[: len(rows) // 3])
        for row in rows[len(rows) // 3 : len(rows) // 2]:
            search.add(*map(float, row))  # blocks of another length, and the state between them
        search.add_rows(rows[len(rows) // 2 :])
        result = search.result()
    finally:
        native.library = library
    state = (search.k, search.k_max, search.k_set, search.set_on_curve, search.restarts)
    return result, search.kept, state, search.excess


def test_the_compiled_search_gives_numpy_s_distances_to_the_bit():
    """The compiled path search (host/native/path_search.c) against numpy's block search, on a
    restart past a cusp, a robot cutting across the rose's loops, a periodic circle run twice
    round with a gap, and set points that jump: every distance, the sums and the state equal."""
    from omnitrack.logs import native

    assert native.library() is not None, "make builds build/host/libomnitrack_logs.so"
    cases = []
    info, xy, setpoint, pos, _, _ = _turning_short()
    pos[4321] = [math.nan, 0.0]
    setpoint[999] = [math.nan, math.nan]
    setpoint[2000] = setpoint[2000] + 3.0  # a jump off the curve and back
    cases.append((info, pos, setpoint))
    info, xy, span, _ = _exact("rose")
    cases.append((info, *_rose_chords(xy, span)))
    info, xy, span, periodic = _exact("circle")
    _, circle_pos = _run(xy, span, periodic, seed=9, offset=0.2)
    circle_pos[1234] = [math.nan, 0.0]
    cases.append((info, circle_pos, None))
    info, xy, span, periodic = _exact("waypoints")
    tau, door = _run(xy, span, periodic, seed=3, offset=0.05)
    cases.append((info, door, xy(tau)))
    restarts = 0
    for info, pos, sp in cases:
        compiled, plain = (_searched(info, pos, sp, c) for c in (True, False))
        assert compiled[:3] == plain[:3]
        assert compiled[3] == plain[3] or (compiled[3] == plain[3] == -math.inf)
        restarts += compiled[2][4]
    assert restarts > 0


def test_the_curve_is_sampled_from_the_trajectories_own_positions():
    """trajectories.positions, which the curve is built from, gives evaluate's x and y to the
    bit, before, along and after each path."""
    t = np.linspace(-1.0, 300.0, 200_001)
    for name, t0 in (("rose", ROSE_T0), ("astroid", ROSE_T0), ("circle", None)):
        full = trajectories.evaluate(name, t, t0)[0][:, :2]
        assert trajectories.positions(name, t, t0).tobytes() == full.tobytes(), name
