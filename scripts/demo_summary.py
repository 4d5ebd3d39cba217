"""`make demo`'s last words: the runs side by side (their metrics.json, on one scenario and
plant): path error, time lost, electrical energy per metre of the path driven; and, given a
plan with a front, the front with the runs on it as points.

usage: demo_summary.py [--front PLAN_DIR --png OUT.png] LABEL=RUN/metrics.json ...
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))

from omnitrack.hil.scenario import load_scenario  # noqa: E402


def _load(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        sys.exit(f"error: {path}: cannot read: {exc}")


def driven_m(metrics: dict) -> float:
    """The length of the path up to where the run's path clock ended."""
    sc = load_scenario(ROOT / "hil" / "scenarios" / f"{metrics['scenario']}.toml")
    end = metrics["simulated_s"] - (metrics.get("time_lag_s") or 0.0)
    t = np.linspace(0.0, max(end, 0.0), 20001)
    X, _, _ = sc.desired(t)
    return float(np.sum(np.hypot(np.diff(X[:, 0]), np.diff(X[:, 1]))))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", metavar="LABEL=METRICS")
    parser.add_argument("--front", type=Path, help="a plan folder whose plan.json has a front")
    parser.add_argument("--png", type=Path, help="where the front with the runs goes")
    args = parser.parse_args(argv)
    rows = []
    for item in args.runs:
        label, _, path = item.partition("=")
        m = _load(Path(path))
        length = driven_m(m)
        rows.append((label, m, length))
    print(f"{'':34s} {'mean path':>10s} {'max path':>9s} {'time lost':>10s} {'energy':>9s}")
    print(f"{'':34s} {'error, mm':>10s} {'error, mm':>9s} {'s':>10s} {'J/m':>9s}")
    for label, m, length in rows:
        print(
            f"{label:34s} {1e3 * m['mean_path_error_m']:10.2f} {1e3 * m['max_path_error_m']:9.2f} "
            f"{m.get('time_lag_s') or 0.0:10.1f} {m['energy_electrical_J'] / length:9.0f}"
        )
    if args.front is not None and args.png is not None:
        from omnitrack.logs import plot

        plan = _load(args.front / "plan.json")
        if not plan.get("front"):
            sys.exit(f"error: {args.front}/plan.json: no front (path plan --front)")
        # a run's point: the time it would take to drive the whole path at its pace, and its
        # energy per metre driven, times the plan's path length (front_png divides by it)
        points = []
        for label, m, length in rows:
            pace = (m["simulated_s"] - (m.get("time_lag_s") or 0.0)) / m["simulated_s"]
            duration = plan["nominal_duration_s"] / pace if pace > 0 else float("inf")
            points.append(
                (label, duration, m["energy_electrical_J"] / length * plan["path_length_m"])
            )
        plot.front_png(
            plan["front"], plan["path_length_m"], args.png, points, title=plan["scenario"]
        )
        print(f"front: {args.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
