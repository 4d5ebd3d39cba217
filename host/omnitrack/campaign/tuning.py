"""`omnitrack gains tune`: each candidate design (omnitrack.design.tune) written as a robot file,
checked by the gains pipeline, and judged by a SIL campaign over the uncertainty box (a campaign
file's distributions and scenarios, the robust controller only); then the error-energy Pareto
front, the chosen design with its provenance, and its check after sampling and quantisation."""

import csv
import dataclasses
import hashlib
import io
import math
from collections.abc import Callable
from pathlib import Path

from omnitrack import input_files
from omnitrack.atomic_files import atomic_outputs, make_dir, write_json_atomic, write_text_atomic
from omnitrack.campaign import engine
from omnitrack.campaign.spec import Campaign
from omnitrack.design import gains, header, tune
from omnitrack.design.robot import load_robot
from omnitrack.errors import InputError
from omnitrack.hil.scenario import load_scenario

PATH_ERROR = "m.mean_path_error_m"
POSITION_ERROR = "m.mean_position_error_m"


@dataclasses.dataclass
class Settings:
    candidates: list  # [tune.Candidate]
    draws: int
    max_saturated: float  # p95 of the saturated fraction
    max_energy_per_m: float  # J per metre of path, mean over the runs
    scheduler: str | None = None
    workers: int | None = None
    options: dict = dataclasses.field(default_factory=dict)  # run options over the box's
    max_lag: float = 1.0  # p95 of the path clock's lag over the run's time


@dataclasses.dataclass
class Outcome:
    evaluations: list
    front: list
    chosen: tune.Evaluation | None
    chosen_path: Path | None
    recheck: tune.Recheck | None


def _sha256(path) -> str:
    return hashlib.sha256(input_files.read_bytes(path, "input file")).hexdigest()


def run(
    robot_path,
    box: Campaign,
    out,
    settings: Settings,
    on_candidate: Callable[[int, int, tune.Evaluation], None] | None = None,
) -> Outcome:
    robot_path, out = Path(robot_path), Path(out)
    robot = load_robot(robot_path)  # the current design must load: it is the baseline
    make_dir(out / "candidates")
    draws = min(settings.draws, box.runs)
    options = {**box.options, **settings.options}
    paths = {}
    for s in box.scenarios:
        sc = load_scenario(s)
        duration = box.duration_s if box.duration_s is not None else sc.duration_s
        paths[s] = tune.RunPath(sc.kind, sc.t0_s, duration)
    evaluations = []
    files = {}  # each candidate's name: its robot file
    for i, cand in enumerate(settings.candidates):
        name = f"{robot.name}_{cand.name}"
        path = files[name] = out / "candidates" / f"{name}.toml"
        comment = (
            f"A candidate of `omnitrack gains tune {robot_path}`: {robot_path} with R x "
            f"{cand.r_scale:g}, Q x {cand.q_scale:g}, gamma = {cand.gamma_frac:g} of its "
            f"largest value, K_P x {cand.kp_scale:g}, K_D x {cand.kd_scale:g}."
        )
        write_text_atomic(path, tune.variant_text(robot_path, cand, name, comment))
        try:
            gains.build(load_robot(path))
        except InputError as exc:
            evaluation = tune.Evaluation(cand, "refused", str(exc))
        else:
            campaign = dataclasses.replace(
                box,
                name=f"{box.name}-{name}",
                controllers=("robust",),
                runs=draws,
                options=options,
            ).with_design(str(path))
            result = engine.run(
                campaign,
                out / "campaigns" / name,
                scheduler=settings.scheduler,
                workers=settings.workers,
                plots=False,
            )
            rows = result.rows
            key = PATH_ERROR if rows and PATH_ERROR in rows[0] else POSITION_ERROR
            evaluation = tune.evaluate_rows(cand, rows, paths, key)
        evaluations.append(evaluation)
        if on_candidate is not None:
            on_candidate(i + 1, len(settings.candidates), evaluation)
    front = tune.pareto(evaluations)
    chosen = tune.choose(
        evaluations, settings.max_saturated, settings.max_energy_per_m, settings.max_lag
    )
    chosen_name = None if chosen is None else f"{robot.name}_{chosen.candidate.name}"
    chosen_path = recheck = None
    if chosen_name is not None:
        text = files[chosen_name].read_text(encoding="utf-8")
        chosen_path = out / "chosen.toml"
        write_text_atomic(chosen_path, text)
        gs = gains.build(load_robot(chosen_path))
        write_text_atomic(out / "chosen_gains.h", header.generate(gs))
        recheck = tune.recheck(gs)
        write_text_atomic(out / "diff.txt", tune.diff_text(robot_path, text, str(chosen_path)))
    _write_tables(out, evaluations, front, chosen)
    write_json_atomic(
        out / "provenance.json",
        {
            "robot_file": str(robot_path),
            "robot_sha256": robot.sha256,
            "uncertainty_file": str(box.path),
            "uncertainty_sha256": _sha256(box.path),
            "scenarios": {s: _sha256(s) for s in box.scenarios},
            "draws": draws,
            "seed": box.seed,
            "link": box.link,
            "run_options": options,
            "constraints": {
                "max_saturated_p95": settings.max_saturated,
                "max_energy_per_m_j": settings.max_energy_per_m,
                "max_time_lag_p95": settings.max_lag,
            },
            "candidates": {
                name: {
                    "file": str(path),
                    "sha256": _sha256(path),
                    "campaign_dir": str(out / "campaigns" / name),
                }
                for name, path in files.items()
            },
            "chosen": chosen_name,
            "recheck": None if recheck is None else _recheck_json(recheck),
        },
    )
    _plot(out / "pareto.png", evaluations, front, chosen)
    return Outcome(evaluations, front, chosen, chosen_path, recheck)


def _recheck_json(r: tune.Recheck) -> dict:
    pair = lambda z: [float(z.real), float(z.imag)]  # noqa: E731
    return {
        "control_period_s": r.period_s,
        "continuous_poles": [pair(p) for p in r.continuous_poles],
        "expected_sampled_poles": [pair(z) for z in r.expected],
        "quantised_sampled_poles": [pair(z) for z in r.sampled_poles],
        "spectral_radius": r.spectral_radius,
        "worst_shift": r.worst_shift,
        "quantisation_shift": r.quantisation_shift,
        "stable": r.stable,
    }


COLUMNS = (
    "name",
    "r_scale",
    "q_scale",
    "gamma_frac",
    "kp_scale",
    "kd_scale",
    "status",
    "runs",
    "error_p95_m",
    "saturated_p95",
    "energy_per_m_j",
    "energy_uRu",
    "time_lag_p95",
    "pareto",
    "chosen",
    "reason",
)


def _write_tables(out: Path, evaluations: list, front: list, chosen) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for e in evaluations:
        c = e.candidate
        w.writerow(
            [
                c.name,
                repr(c.r_scale),
                repr(c.q_scale),
                repr(c.gamma_frac),
                repr(c.kp_scale),
                repr(c.kd_scale),
                e.status,
                e.runs,
                _cell(e.error_p95_m),
                _cell(e.saturated_p95),
                _cell(e.energy_per_m_j),
                _cell(e.energy_uRu),
                _cell(e.lag_p95),
                int(e in front),
                int(e is chosen),
                e.reason or "",
            ]
        )
    write_text_atomic(out / "pareto.csv", buf.getvalue())


def _cell(v: float) -> str:
    return repr(v) if math.isfinite(v) else ""


def _plot(path: Path, evaluations: list, front: list, chosen) -> None:
    ok = [e for e in evaluations if e.status == "ok" and math.isfinite(e.energy_per_m_j)]
    if not ok:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lagged = any(math.isfinite(e.lag_p95) and e.lag_p95 > 0.0 for e in ok)
    fig, axes = plt.subplots(1, 2 if lagged else 1, figsize=(14 if lagged else 8, 5.5))
    ax = axes[0] if lagged else axes
    try:
        ax.scatter(
            [e.energy_per_m_j for e in ok],
            [1e3 * e.error_p95_m for e in ok],
            c="0.6",
            label="candidates",
        )
        ax.plot(
            [e.energy_per_m_j for e in front],
            [1e3 * e.error_p95_m for e in front],
            "o-",
            c="C0",
            label="Pareto front",
        )
        if chosen is not None:
            ax.scatter(
                [chosen.energy_per_m_j],
                [1e3 * chosen.error_p95_m],
                marker="*",
                s=250,
                c="C3",
                label=f"chosen: {chosen.candidate.name}",
                zorder=3,
            )
        ax.set_xlabel("electrical energy per metre of path driven (J/m), mean over the runs")
        ax.set_ylabel("p95 of the mean tracking error (mm)")
        ax.set_xscale("log")  # a clock held at its floor drives few metres: J/m spans decades
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend()
        if lagged:
            # time scaling's price: the slower the clock, the smaller the error
            lx = axes[1]
            lx.scatter([e.lag_p95 for e in ok], [1e3 * e.error_p95_m for e in ok], c="0.6")
            for e in ok:
                lx.annotate(e.candidate.name, (e.lag_p95, 1e3 * e.error_p95_m), fontsize=7)
            if chosen is not None:
                lx.scatter([chosen.lag_p95], [1e3 * chosen.error_p95_m], marker="*", s=250, c="C3")
            lx.set_xlabel("p95 of the path clock's lag over the run's time")
            lx.set_ylabel("p95 of the mean tracking error (mm)")
            lx.set_yscale("log")
            lx.grid(True, alpha=0.3)
        fig.tight_layout()
        with atomic_outputs([path]) as (tmp,):
            fig.savefig(tmp, dpi=110, format="png")
    finally:
        plt.close(fig)


def summary_table(outcome: Outcome) -> str:
    lines = [
        f"{'candidate':<34} {'status':<8} {'p95 err mm':>10} {'sat p95':>8} {'J/m':>9} "
        f"{'lag p95':>8}  note"
    ]
    for e in outcome.evaluations:
        note = "chosen" if e is outcome.chosen else ("front" if e in outcome.front else "")
        if e.status != "ok":
            note = (e.reason or "")[:60]
        lines.append(
            f"{e.candidate.name:<34} {e.status:<8} {1e3 * e.error_p95_m:>10.3f} "
            f"{e.saturated_p95:>8.3f} {e.energy_per_m_j:>9.1f} {e.lag_p95:>8.3f}  {note}"
        )
    return "\n".join(lines)
