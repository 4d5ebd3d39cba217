"""DIR/tracking.png: path, pose against time, errors and inputs, streamed from the run's log."""

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from omnitrack.hil.logsteps import RunLog  # noqa: E402
from omnitrack.metrics import wrap_angle  # noqa: E402

MAX_POINTS = 4000


def _series(log_path):
    """Decimated arrays (t, x_d, x, e, u, duty) from one pass over the log."""
    log = RunLog(log_path)
    cols = {k: [] for k in ("t", "xd", "x", "e", "u", "duty")}
    stride = None
    for step in log.steps():
        if stride is None:
            stride = max(1, log.info.steps // MAX_POINTS)
            period = log.info.control_period_s
        if step.seq % stride:
            continue
        tel, pl = step.telemetry, step.plant
        cols["t"].append(step.seq * period)
        cols["xd"].append(tuple(tel.x_d))
        cols["x"].append(tuple(pl.x))
        cols["e"].append(
            (tel.x_d[0] - pl.x[0], tel.x_d[1] - pl.x[1], wrap_angle(tel.x_d[2] - pl.x[2]))
        )
        cols["u"].append(tuple(tel.u))
        cols["duty"].append(tuple(tel.duty))
    out = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    if len(out["t"]):
        # The firmware reports theta_d wrapped to [-pi, pi); the plant's theta is continuous.
        out["xd"][:, 2] = np.unwrap(out["xd"][:, 2])
        out["xd"][:, 2] += 2 * np.pi * np.round((out["x"][0, 2] - out["xd"][0, 2]) / (2 * np.pi))
    return out, log.info


def tracking_png(log_path, out_path: Path, title: str = "") -> None:
    s, info = _series(log_path)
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
    tmp = out_path.with_name(out_path.name + ".tmp")
    fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    os.replace(tmp, out_path)


def _u_limits(u, limit):
    """The whole of u, and the limit too unless it is lifted far above u."""
    peak = max(float(np.abs(u).max()) if u.size else 0.0, 1e-3)
    top = 1.1 * (max(peak, limit) if limit < 3 * peak else peak)
    return -top, top
