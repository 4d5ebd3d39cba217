"""The figures of a Monte-Carlo campaign, drawn from the rows of its runs.parquet: the position
error's histogram, the error against the drawn load mass, armature resistance and the energy
spent, and the robust controller against the nonrobust one on the same drawn plants."""

import math
from pathlib import Path

from omnitrack.atomic_files import atomic_outputs, make_dir
from omnitrack.errors import InputError

ERROR = "m.mean_position_error_m"
MASS = "p.load_mass_kg"
RESISTANCE = "p.armature_resistance_ohm"
ENERGY = "m.energy_uRu"
DPI = 110
SIZE = (12.0, 7.0)  # inches, every figure: the subplots share it
BINS = 30
ERROR_LABEL = "mean position error (mm)"


def write_plots(rows: list[dict], out_dir: Path) -> list[Path]:
    """Writes the campaign's PNGs into out_dir and returns their paths, those that have nothing
    to show left out."""
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window

    usable = [r for r in rows if _value(r, ERROR) is not None]
    if not usable:
        raise InputError("no run has metrics to plot")
    out_dir = Path(out_dir)
    make_dir(out_dir)
    scenarios = sorted({r["scenario"] for r in usable})
    titles = _titles(scenarios)
    # one colour per controller in every figure
    colours = {c: f"C{i}" for i, c in enumerate(sorted({str(r["controller"]) for r in usable}))}
    written = [out_dir / "error_histogram.png"]
    _save(_histogram(usable, scenarios, titles, colours), written[0])
    for name, key, label in (
        ("error_vs_mass.png", MASS, "load mass (kg)"),
        ("error_vs_resistance.png", RESISTANCE, "armature resistance (Ω)"),
        ("error_vs_energy.png", ENERGY, r"energy $\int U^T R U\,dt$ (U normalised, s)"),
    ):
        fig = _scatter(usable, scenarios, titles, colours, key, label)
        if fig is not None:
            written.append(out_dir / name)
            _save(fig, written[-1])
    fig = _paired(rows, scenarios, titles)
    if fig is not None:
        written.append(out_dir / "robust_vs_nonrobust.png")
        _save(fig, written[-1])
    return written


def pairs(rows: list[dict], scenario: str) -> list[tuple[float, float]]:
    """(nonrobust, robust) mean position errors in metres, one pair per draw of `scenario` whose
    two runs both have a finite error, in the order of the draws."""
    found: dict[str, dict[int, float | None]] = {"nonrobust": {}, "robust": {}}
    for r in rows:
        if r.get("scenario") != scenario or r.get("controller") not in found:
            continue
        mine = found[r["controller"]]
        # a draw run twice by one controller (merged campaigns) has no single partner
        mine[r["index"]] = None if r["index"] in mine else _value(r, ERROR)
    out = []
    for index in sorted(found["nonrobust"].keys() & found["robust"].keys()):
        nonrobust, robust = found["nonrobust"][index], found["robust"][index]
        if nonrobust is not None and robust is not None:
            out.append((nonrobust, robust))
    return out


def _value(row: dict, key: str) -> float | None:
    """The row's value of key as a float, or None when it is missing, not a number or not
    finite."""
    v = row.get(key)
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
        return None
    return float(v)


def _mm(row: dict) -> float:
    """The mean position error in mm of a row known to have a finite one."""
    return 1e3 * float(row[ERROR])


def _titles(scenarios: list[str]) -> dict[str, str]:
    """The scenario file's stem, or its whole path where two scenarios share a stem."""
    stems = [Path(s).stem for s in scenarios]
    return {s: stem if stems.count(stem) == 1 else s for s, stem in zip(scenarios, stems)}


def _figure(count: int):
    import matplotlib.pyplot as plt

    cols = math.ceil(math.sqrt(count))
    rows = math.ceil(count / cols)
    fig, axes = plt.subplots(rows, cols, figsize=SIZE, dpi=DPI, squeeze=False, layout="constrained")
    flat = list(axes.flat)
    for ax in flat[count:]:
        ax.set_visible(False)
    return fig, flat[:count]


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    try:
        # the temporary name has no .png, so the format is named
        with atomic_outputs([path]) as (tmp,):
            fig.savefig(tmp, format="png", dpi=DPI)
    finally:
        plt.close(fig)


def _spans_decades(values: list[float]) -> bool:
    return bool(values) and min(values) > 0 and max(values) > 10 * min(values)


def _histogram(rows, scenarios, titles, colours):
    import numpy as np

    fig, axes = _figure(len(scenarios))
    for ax, scenario in zip(axes, scenarios):
        mine = [r for r in rows if r["scenario"] == scenario]
        every = [_mm(r) for r in mine]
        lo, hi = min(every), max(every)
        # a few diverged runs would squeeze the rest into one bin: log bins when they spread far
        log = _spans_decades(every)
        if log:
            bins = np.geomspace(lo, hi, BINS + 1)
        elif hi > lo:
            bins = np.linspace(lo, hi, BINS + 1)
        else:
            bins = np.linspace(lo - 0.5, hi + 0.5, BINS + 1)
        for controller, colour in colours.items():
            errors = [_mm(r) for r in mine if r["controller"] == controller]
            if errors:
                ax.hist(errors, bins=bins, histtype="step", lw=1.5, color=colour, label=controller)
        if log:
            ax.set_xscale("log")
        ax.set(xlabel=ERROR_LABEL, ylabel="runs", title=titles[scenario])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("mean position error per run")
    return fig


def _scatter(rows, scenarios, titles, colours, key, label):
    """The error against key, or None when no run with an error has key."""
    values = [(r, _value(r, key)) for r in rows]
    points = [(r, x) for r, x in values if x is not None]
    if not points:
        return None
    fig, axes = _figure(len(scenarios))
    for ax, scenario in zip(axes, scenarios):
        mine = [(r, x) for r, x in points if r["scenario"] == scenario]
        for controller, colour in colours.items():
            xs = [x for r, x in mine if r["controller"] == controller]
            ys = [_mm(r) for r, _ in mine if r["controller"] == controller]
            if xs:
                ax.scatter(xs, ys, s=10, alpha=0.6, color=colour, label=controller)
        if _spans_decades([x for _, x in mine]):
            ax.set_xscale("log")
        ax.set(xlabel=label, ylabel=ERROR_LABEL, title=titles[scenario])
        ax.grid(alpha=0.3)
        if mine:
            ax.legend(fontsize=8)
    fig.suptitle(f"mean position error against {label.split(' (')[0]}")
    return fig


def _paired(rows, scenarios, titles):
    """Robust against nonrobust on the same draws, or None when no draw has both."""
    found = {s: pairs(rows, s) for s in scenarios}
    found = {s: p for s, p in found.items() if p}
    if not found:
        return None
    fig, axes = _figure(len(found))
    for ax, (scenario, mine) in zip(axes, found.items()):
        xs = [1e3 * n for n, _ in mine]
        ys = [1e3 * r for _, r in mine]
        lower = sum(r < n for n, r in mine)
        ax.scatter(xs, ys, s=10, alpha=0.6, color="C2", label="one draw of the plant")
        lo, hi = min(xs + ys), max(xs + ys)
        ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="y = x")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set(
            xlabel="nonrobust: mean position error (mm)",
            ylabel="robust: mean position error (mm)",
            title=f"{titles[scenario]}: robust lower in {lower} of {len(mine)}",
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle("robust against nonrobust controller on the same plants")
    return fig
