"""`make demo`'s last words: three lines on what differs between two runs' metrics.json (the
paper's design, then the tuned design with time scaling) on the same scenario and plant."""

import json
import sys
from pathlib import Path


def _load(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        sys.exit(f"error: {path}: cannot read the run's metrics: {exc}")


def main(paper_path: Path, tuned_path: Path) -> int:
    paper, tuned = _load(paper_path), _load(tuned_path)
    path_error = "mean_path_error_m" in paper and "mean_path_error_m" in tuned
    if path_error:
        print(
            f"distance to the path, mean: {1e3 * paper['mean_path_error_m']:.1f} mm with the "
            f"paper's design, {1e3 * tuned['mean_path_error_m']:.1f} mm tuned with time scaling "
            f"(max {1e3 * paper['max_path_error_m']:.0f} and {1e3 * tuned['max_path_error_m']:.0f} mm)"
        )
    else:
        print(
            f"mean position error: {1e3 * paper['mean_position_error_m']:.1f} mm with the paper's design, "
            f"{1e3 * tuned['mean_position_error_m']:.1f} mm tuned"
        )
    print(
        f"saturated steps: {100 * paper['saturated_fraction']:.1f} % against "
        f"{100 * tuned['saturated_fraction']:.1f} %; electrical energy "
        f"{paper['energy_electrical_J'] / 1e3:.1f} kJ against {tuned['energy_electrical_J'] / 1e3:.1f} kJ"
    )
    lag = tuned.get("time_lag_s")
    print(
        "the tuned run slowed its path clock where the supply could not follow and ended "
        f"{lag:.1f} s behind the wall clock"
        if lag is not None
        else "the tuned run kept the path's own clock"
    )
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: demo_summary.py PAPER/metrics.json TUNED/metrics.json")
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2])))
