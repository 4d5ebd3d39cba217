"""`omnitrack hil table5`: the paper's four simulations of Table 5 on the bench, measured
values beside the printed ones. The plant and the metric are those of every other run."""

import hashlib
import json
from pathlib import Path

from omnitrack.hil import bench, paths
from omnitrack.hil.paths import SCENARIOS
from omnitrack.hil.scenario import load_scenario
from omnitrack.util_io import write_json_atomic

RUNS = [
    ("rose-paper", "nonrobust"),
    ("rose-paper", "robust"),
    ("astroid-paper", "nonrobust"),
    ("astroid-paper", "robust"),
]
PLANT = "changed"
AXES = [("x position", "m"), ("y position", "m"), ("orientation θ", "rad")]


def _compiled_gains(firmware: Path) -> str:
    """The robot file whose header the firmware was built with: the header embeds the robot
    file's SHA-256 (OT_GAINS_ROBOT_SHA256), which the binary carries as a string."""
    try:
        data = firmware.read_bytes()
    except OSError:
        return "unknown"
    for robot in sorted((paths.REPO / "gains").glob("*.toml")):
        if hashlib.sha256(robot.read_bytes()).hexdigest().encode() in data:
            return f"gains/{robot.name}"
    return "unknown"


def run(
    out: Path,
    duration_s=None,
    firmware=None,
    realtime=False,
    quiet=False,
    timeout_s=None,
    step_timeout_s=5.0,
) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, controller in RUNS:
        scenario = load_scenario(SCENARIOS / f"{name}.toml")
        req = bench.Request(
            scenario=scenario,
            controller=controller,
            plant=PLANT,
            out_dir=out / f"{name}-{controller}",
            duration_s=duration_s,
            firmware=firmware,
            realtime=realtime,
            quiet=quiet,
            timeout_s=timeout_s,
            step_timeout_s=step_timeout_s,
        )
        m = bench.run(req)
        if not quiet:
            print(bench.summary(m, req.out_dir))
        rows.append(
            {
                "scenario": name,
                "controller": controller,
                "plant": PLANT,
                "simulated_s": m["simulated_s"],
                "t0_s": scenario.t0_s,
                "u_limit": scenario.u_limit,
                "mean_abs_error": m["mean_abs_error"],
                "paper_mean_abs_error": scenario.paper[f"mean_abs_error_{controller}"],
                "max_abs_error": m["max_abs_error"],
                "energy_uRu": m["energy_uRu"],
                "energy_electrical_J": m["energy_electrical_J"],
                "peak_abs_u": m["peak_abs_u"],
                "saturated_fraction": m["saturated_fraction"],
                "ok": m["ok"],
                "metrics": str(req.out_dir / "metrics.json"),
            }
        )
    fw = Path(firmware) if firmware else paths.FIRMWARE_BIN
    result = {"plant": PLANT, "firmware": str(fw), "gains": _compiled_gains(fw), "runs": rows}
    write_json_atomic(out / "table5.json", result)
    text = render(result)
    tmp = out / "table5.md.tmp"
    tmp.write_text(text)
    tmp.replace(out / "table5.md")
    if not quiet:
        print(text)
        print(f"wrote {out / 'table5.md'} and {out / 'table5.json'}")
    return result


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
        label = f"{r['scenario'].split('-')[0]}, {'robust' if r['controller'] == 'robust' else 'non-robust'}"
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
