"""`omnitrack hil table5`: the paper's four simulations of Table 5 on the bench, measured
values beside the printed ones. The plant and the metric are those of every other run; the
four runs may go in parallel, each pinned to a core of its own."""

import concurrent.futures
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

from omnitrack.atomic_files import make_dir, write_json_atomic, write_text_atomic
from omnitrack.errors import InputError
from omnitrack.hil import bench, compiled, target
from omnitrack.hil.request import Progress, Request, Result, Status
from omnitrack.hil.scenario import SCENARIOS_DIR, load_scenario

RUNS = [
    ("rose-paper", "nonrobust"),
    ("rose-paper", "robust"),
    ("astroid-paper", "nonrobust"),
    ("astroid-paper", "robust"),
]
PLANT = "changed"
AXES = [("x position", "m"), ("y position", "m"), ("orientation θ", "rad")]


@dataclasses.dataclass(frozen=True)
class Table5:
    status: Status
    results: list  # [Result] of the runs that ended, in the order of RUNS
    table: dict | None  # what table5.json holds; None when a run failed
    message: str | None = None  # the first failed run and its cause


def compiled_gains(executable: Path, robot_files) -> str:
    """The robot file whose header the firmware was built with: the header embeds the robot
    file's SHA-256 (OT_GAINS_ROBOT_SHA256), which the binary carries as a string."""
    return compiled.compiled_design(executable, robot_files)["robot_file"] or "unknown"


def requests(out: Path, scenarios_dir: Path = SCENARIOS_DIR, **options) -> list[Request]:
    """The four runs; `options` are the Request fields they share (duration_s, target, ...)."""
    reqs = []
    for name, controller in RUNS:
        scenario = load_scenario(Path(scenarios_dir) / f"{name}.toml")
        key = f"mean_abs_error_{controller}"
        paper = scenario.paper.get(key)
        if not (isinstance(paper, list) and len(paper) == 3):
            raise InputError(f"{scenario.path}: paper.{key}: must list the paper's three errors")
        reqs.append(
            Request(
                scenario=scenario,
                controller=controller,
                plant=PLANT,
                out_dir=Path(out) / f"{name}-{controller}",
                **options,
            )
        )
    return reqs


def run(
    reqs: list[Request],
    out: Path,
    jobs: int = 1,
    on_progress: Callable[[Progress], None] | None = None,
    on_result: Callable[[Result], None] | None = None,
) -> Table5:
    """Runs the requests, `jobs` at a time; writes table5.json and table5.md once all are ok."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"jobs: must be a positive integer, got {jobs!r}")
    out = Path(out)
    # made by the first run that passes its checks (each run's folder is inside it), so that
    # input the bench refuses leaves nothing behind
    results: list[Result | None] = [None] * len(reqs)
    failure = None
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(bench.run, r, on_progress): i for i, r in enumerate(reqs)}
        try:
            for future in concurrent.futures.as_completed(futures):
                if future.cancelled():
                    continue  # not started after a failure
                res = future.result()
                results[futures[future]] = res
                if on_result is not None:
                    on_result(res)
                if not res.ok and failure is None:
                    failure = res
                    for other in futures:
                        other.cancel()  # those not yet started; the running ones finish
        except BaseException:
            for other in futures:
                other.cancel()
            raise
    done = [r for r in results if r is not None]
    if failure is not None:
        return Table5(Status.FAILED, done, None, f"{failure.label}: {failure.message}")

    rows = []
    for req, res in zip(reqs, done):
        m, sc = res.metrics or {}, req.scenario
        rows.append(
            {
                "scenario": sc.name,
                "controller": req.controller,
                "plant": req.plant,
                "simulated_s": m["simulated_s"],
                "t0_s": sc.t0_s,
                "u_limit": sc.u_limit,
                "mean_abs_error": m["mean_abs_error"],
                "paper_mean_abs_error": sc.paper[f"mean_abs_error_{req.controller}"],
                "max_abs_error": m["max_abs_error"],
                "energy_uRu": m["energy_uRu"],
                "energy_electrical_J": m["energy_electrical_J"],
                "peak_abs_u": m["peak_abs_u"],
                "saturated_fraction": m["saturated_fraction"],
                "ok": m["ok"],
                "metrics": str(req.out_dir / "metrics.json"),
            }
        )
    first = reqs[0]
    # what ran the control: the firmware, or in SIL the plant that holds it
    exe = first.firmware or first.plant_executable or target.create(first.target).executable
    if first.design is not None:
        gains = str(first.design["robot_file"])
    else:
        robot_dirs = {Path(r.scenario.robot.path).parent for r in reqs}
        gains = compiled_gains(exe, [p for d in robot_dirs for p in d.glob("*.toml")])
    table = {
        "plant": PLANT,
        "target": first.target,
        "firmware": str(exe),
        "gains": gains,
        "runs": rows,
    }
    make_dir(out)
    write_json_atomic(out / "table5.json", table)
    write_text_atomic(out / "table5.md", render(table))
    return Table5(Status.OK, done, table)


def _ratio(rows, scenario, axis):
    by = {r["controller"]: r for r in rows if r["scenario"] == scenario}
    measured = by["nonrobust"]["mean_abs_error"][axis] / max(
        by["robust"]["mean_abs_error"][axis], 1e-300
    )
    paper = (
        by["nonrobust"]["paper_mean_abs_error"][axis] / by["robust"]["paper_mean_abs_error"][axis]
    )
    return paper, measured


def render(result: dict) -> str:
    rows = result["runs"]
    sim = sorted({r["simulated_s"] for r in rows})
    head = ["| Mean tracking error (changed plant) |"]
    rule = ["|---|"]
    for r in rows:
        flavour = "robust" if r["controller"] == "robust" else "non-robust"
        label = f"{r['scenario'].split('-')[0]}, {flavour}"
        head.append(f" {label}: paper | measured |")
        rule.append("---:|---:|")
    lines = [
        "# Table 5 on the bench",
        "",
        "The paper's four simulations with the parameters changed (m = 26 kg, r0 = 0.3 m, "
        "alpha = pi/3, R_a = 0.76 ohm, Coulomb friction [0.2, 0.2, 0.3] N), run with the "
        "firmware in the loop against the plant emulator: t0 = 150 s, actuator limit lifted "
        f"(u_limit = {rows[0]['u_limit']:g}), {', '.join(f'{s:g}' for s in sim)} s simulated. "
        "Errors are the mean over the run of |X_d - X| for the true pose (theta wrapped).",
        "",
        f"Firmware: `{result['firmware']}`, compiled with the gains of `{result['gains']}`.",
        "",
        "".join(head),
        "".join(rule),
    ]
    for i, (name, unit) in enumerate(AXES):
        cells = [f"| {name} ({unit}) |"]
        for r in rows:
            cells.append(f" {r['paper_mean_abs_error'][i]:.4g} | {r['mean_abs_error'][i]:.4g} |")
        lines.append("".join(cells))
    for key, name in [
        ("energy_uRu", "∫UᵀRU dt"),
        ("energy_electrical_J", "electrical energy (J)"),
        ("peak_abs_u", "peak abs(u)"),
    ]:
        lines.append(f"| {name} |" + "".join(f" – | {r[key]:.4g} |" for r in rows))
    lines += [
        "",
        "Reduction of the mean error by the robust compensation (non-robust / robust):",
        "",
        "| | paper | measured |",
        "|---|---:|---:|",
    ]
    for scenario in ("rose-paper", "astroid-paper"):
        for i, (name, _) in enumerate(AXES):
            paper, measured = _ratio(rows, scenario, i)
            lines.append(f"| {scenario.split('-')[0]}, {name} | {paper:.3g} | {measured:.3g} |")
    lines.append("")
    return "\n".join(lines)


def load(path: Path) -> dict:
    return json.loads(Path(path).read_text())
