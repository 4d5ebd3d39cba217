"""`omnitrack log plot` and the overlay of `log compare`: matplotlib figures of a run."""

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from omnitrack.errors import UserError  # noqa: E402
from omnitrack.util_io import atomic_outputs  # noqa: E402

AXES = ("x", "y", "theta")
UNITS = ("m", "m", "rad")
FORMATS = (".png", ".svg")


def check_output(path):
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise UserError(f"{path}: output must end in .png or .svg")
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
        raise UserError("no telemetry_t or plant_state_t messages in the selection")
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
