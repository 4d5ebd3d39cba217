"""Every figure of a run: the bench's DIR/tracking.png (true pose, from the paired steps),
`omnitrack log plot` (any telemetry and plant channels) and the overlay of `log compare`."""

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from omnitrack.atomic_files import atomic_outputs  # noqa: E402
from omnitrack.design.control import wrap_angles  # noqa: E402
from omnitrack.errors import InputError  # noqa: E402
from omnitrack.logs.run_record import read_run, require_info  # noqa: E402

AXES = ("x", "y", "theta")
UNITS = ("m", "m", "rad")
FORMATS = (".png", ".svg")
MAX_POINTS = 4000  # tracking.png: steps drawn, at most


def check_output(path):
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise InputError(f"{path}: output must end in .png or .svg")
    return ext[1:]


def tracking_figure(series, title):
    """Path against desired path; errors and u against time, for every selected channel."""
    fig = plt.figure(figsize=(12, 9), dpi=100)
    grid = fig.add_gridspec(3, 2)
    path_ax = fig.add_subplot(grid[:, 0])
    err_ax = fig.add_subplot(grid[0, 1])
    ang_ax = fig.add_subplot(grid[1, 1])
    u_ax = fig.add_subplot(grid[2, 1])
    tel = [s for s in series.values() if s.type_name == "telemetry_t"]
    plant = [s for s in series.values() if s.type_name == "plant_state_t"]
    if not tel and not plant:
        raise InputError("no telemetry_t or plant_state_t messages in the selection")
    for s in tel:
        path_ax.plot(s["x_d"][:, 0], s["x_d"][:, 1], "k--", lw=1, label=f"desired ({s.channel})")
        if not plant:
            path_ax.plot(
                s["x_est"][:, 0], s["x_est"][:, 1], lw=1.2, label=f"estimated ({s.channel})"
            )
        t = s.t()
        for i, name in enumerate(("e_x", "e_y")):
            err_ax.plot(t, s["e"][:, i], lw=1, label=f"{name} ({s.channel})")
        ang_ax.plot(t, s["e"][:, 2], lw=1, label=f"e_theta ({s.channel})")
        for i in range(3):
            u_ax.plot(t, s["u"][:, i], lw=0.8, label=f"u{i + 1} ({s.channel})")
    for s in plant:
        path_ax.plot(s["x"][:, 0], s["x"][:, 1], lw=1.2, label=f"actual ({s.channel})")
    path_ax.set(xlabel="x (m)", ylabel="y (m)", title="path")
    path_ax.set_aspect("equal", adjustable="datalim")
    err_ax.set(ylabel="position error (m)", title="tracking error (firmware estimate)")
    ang_ax.set(ylabel="heading error (rad)")
    u_ax.set(xlabel="time (s)", ylabel="u (normalised)", title="control input")
    for ax in (path_ax, err_ax, ang_ax, u_ax):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def overlay_figure(runs, title):
    """runs: [(label, series)]; the desired path once, then every run's actual path."""
    fig, ax = plt.subplots(figsize=(8, 8), dpi=100)
    drawn_desired = False
    for label, series in runs:
        for s in series.values():
            if s.type_name == "telemetry_t" and not drawn_desired:
                ax.plot(s["x_d"][:, 0], s["x_d"][:, 1], "k--", lw=1, label="desired")
                drawn_desired = True
        plant = [s for s in series.values() if s.type_name == "plant_state_t"]
        tel = [s for s in series.values() if s.type_name == "telemetry_t"]
        if plant:
            ax.plot(plant[0]["x"][:, 0], plant[0]["x"][:, 1], lw=1.2, label=label)
        elif tel:
            ax.plot(
                tel[0]["x_est"][:, 0], tel[0]["x_est"][:, 1], lw=1.2, label=f"{label} (estimate)"
            )
    ax.set(xlabel="x (m)", ylabel="y (m)", title=title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def save(fig, path):
    fmt = check_output(path)
    with atomic_outputs([path]) as (tmp,):
        fig.savefig(tmp, format=fmt)
    plt.close(fig)


# DIR/tracking.png of a bench run


def _run_series(log_path):
    """Decimated arrays (t, x_d, x, e, u, duty) of the run's steps."""
    run = read_run(log_path)
    if run.info is None and not len(run.telemetry):
        return {"t": np.zeros(0)}, None  # no run: nothing to plot
    info = require_info(run, log_path)
    tel, pl = run.telemetry, run.plant
    stride = max(1, info.steps // MAX_POINTS)
    x_d = tel["x_d"].astype(float)
    # steps whose telemetry the link did not carry in full (CAN's slow telemetry) are left out
    keep = (tel["seq"] % stride == 0) & ~np.isnan(x_d[:, 0])
    x_d, x = x_d[keep], pl["x"].astype(float)[keep]
    e = x_d - x
    e[:, 2] = wrap_angles(e[:, 2])
    out = {
        "t": tel["seq"][keep].astype(float) * info.control_period_s,
        "xd": x_d,
        "x": x,
        "e": e,
        "u": tel["u"].astype(float)[keep],
        "duty": tel["duty"].astype(float)[keep],
    }
    if len(out["t"]):
        # The firmware reports theta_d wrapped to [-pi, pi); the plant's theta is continuous.
        out["xd"][:, 2] = np.unwrap(out["xd"][:, 2])
        out["xd"][:, 2] += 2 * np.pi * np.round((out["x"][0, 2] - out["xd"][0, 2]) / (2 * np.pi))
    return out, info


def tracking_png(log_path, out_path: Path, title: str = "") -> None:
    s, info = _run_series(log_path)
    if len(s["t"]) == 0:
        return
    fig = plt.figure(figsize=(13, 9), layout="constrained")
    grid = fig.add_gridspec(3, 3)
    ax = fig.add_subplot(grid[:2, 0])
    ax.plot(s["xd"][:, 0], s["xd"][:, 1], "k--", lw=1, label="desired X_d")
    ax.plot(s["x"][:, 0], s["x"][:, 1], "C0", lw=1.2, label="true pose")
    if info.has_door:
        cx, cy = info.door_centre
        h, half = info.door_heading, info.door_width_m / 2
        nx, ny = -math.sin(h), math.cos(h)
        for side in (-1, 1):
            ax.plot(
                [cx + side * half * nx, cx + side * 2 * half * nx],
                [cy + side * half * ny, cy + side * 2 * half * ny],
                "r",
                lw=3,
            )
    ax.set_aspect("equal", "datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("path")
    ax.legend(loc="best", fontsize=8)
    names = [("x", "m"), ("y", "m"), ("theta", "rad")]
    for i, (name, unit) in enumerate(names):
        a = fig.add_subplot(grid[i, 1])
        a.plot(s["t"], s["xd"][:, i], "k--", lw=1, label="desired")
        a.plot(s["t"], s["x"][:, i], "C0", lw=1, label="true")
        a.set_ylabel(f"{name} ({unit})")
        if i == 0:
            a.set_title("pose against time")
            a.legend(fontsize=8)
        b = fig.add_subplot(grid[i, 2])
        b.plot(s["t"], s["e"][:, i], "C3", lw=1)
        b.set_ylabel(f"e_{name} ({unit})")
        if i == 0:
            b.set_title("tracking error X_d - X (true)")
    for a in fig.axes[1:]:
        a.grid(alpha=0.3)
    a = fig.add_subplot(grid[2, 0])
    for i in range(3):
        a.plot(s["t"], s["u"][:, i], f"C{i}", lw=0.8, label=f"u{i + 1}")
    a.axhline(info.u_limit, color="k", lw=0.6, ls=":")
    a.axhline(-info.u_limit, color="k", lw=0.6, ls=":")
    a.set_ylim(*_u_limits(s["u"], info.u_limit))
    a.set_xlabel("t (s)")
    a.set_ylabel("u (normalised)")
    a.set_title("input u (Eq. 14), limit dotted")
    a.legend(fontsize=8, ncol=3)
    a.grid(alpha=0.3)
    fig.suptitle(title)
    try:
        with atomic_outputs([out_path]) as (tmp,):
            fig.savefig(tmp, format="png", dpi=90)
    finally:
        plt.close(fig)


def _u_limits(u, limit):
    """The whole of u, and the limit too unless it is lifted far above u."""
    peak = max(float(np.nanmax(np.abs(u))) if np.isfinite(u).any() else 0.0, 1e-3)
    top = 1.1 * (max(peak, limit) if limit < 3 * peak else peak)
    return -top, top


# DIR/plan.png of `omnitrack path plan`


def plan_png(s, rate, abs_u, u_max: float, out_path: Path, title: str = "") -> None:
    """The planned clock rate and the largest |u_i| along the path's nominal time, the input
    limit drawn."""
    step = max(1, len(s) // MAX_POINTS)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), dpi=100, sharex=True)
    top.plot(s[::step], rate[::step], lw=1.0)
    top.set_ylabel("clock rate r = ds/dt")
    top.set_ylim(bottom=0.0)
    top.grid(True, alpha=0.3)
    bottom.plot(s[::step], abs_u[::step], lw=1.0, label="max |u_i|")
    bottom.axhline(u_max, color="r", ls="--", lw=1.0, label=f"limit {u_max:g}")
    bottom.set_xlabel("path time s (the nominal path's clock), s")
    bottom.set_ylabel("|u|")
    bottom.set_ylim(bottom=0.0)
    bottom.grid(True, alpha=0.3)
    bottom.legend(loc="lower right")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save(fig, out_path)


def front_png(front, length_m: float, out_path: Path, points=(), title: str = "") -> None:
    """The least electrical energy per metre against the duration (the front of `path plan
    --front`), with runs as labelled points: (label, duration_s, energy_j)."""
    fig, ax = plt.subplots(figsize=(8, 5), dpi=100)
    d = [p["duration_s"] for p in front]
    e = [p["energy_j_without_regeneration"] / length_m for p in front]
    ax.plot(d, e, "o-", label="least energy (plan)")
    for label, duration, energy in points:  # named in the legend: a label beside a point may
        ax.plot([duration], [energy / length_m], "s", label=label)  # leave the axes
    ax.set_xlabel("duration, s")
    ax.set_ylabel("electrical energy per metre of path, J/m")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    save(fig, out_path)
