"""The table of `make hinf-design`: the feedback without U_H, the paper's design and the
textbook H-infinity design, run by run, from the metrics.json of each.

usage: compare_designs.py DIR SCENARIO...
DIR holds DESIGN/SCENARIO/metrics.json for nonrobust, paper and hinf. Prints a Markdown table;
exit 2 for a missing or unreadable run.
"""

import json
import sys
from pathlib import Path

DESIGNS = ("nonrobust", "paper", "hinf")
ROWS = [
    # (label, metrics key, index or None, format)
    ("mean abs error x (m)", "mean_abs_error", 0, "{:.4f}"),
    ("mean abs error y (m)", "mean_abs_error", 1, "{:.4f}"),
    ("mean abs error θ (rad)", "mean_abs_error", 2, "{:.4f}"),
    ("max abs error x (m)", "max_abs_error", 0, "{:.4f}"),
    ("max abs error y (m)", "max_abs_error", 1, "{:.4f}"),
    ("max abs error θ (rad)", "max_abs_error", 2, "{:.4f}"),
    ("∫UᵀRU dt (energy_uRu)", "energy_uRu", None, "{:.2f}"),
    ("∫U_HᵀRU_H dt (energy_uhRuh)", "energy_uhRuh", None, "{:.3f}"),
    ("electrical energy (J)", "energy_electrical_J", None, "{:.4g}"),
    ("peak abs(u)", "peak_abs_u", None, "{:.3f}"),
    ("saturated fraction", "saturated_fraction", None, "{:.1%}"),
]


def load(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        print(f"error: {path}: {exc}", file=sys.stderr)
        sys.exit(2)


def main(argv) -> int:
    if len(argv) < 2:
        print("usage: compare_designs.py DIR SCENARIO...", file=sys.stderr)
        return 2
    root, scenarios = Path(argv[0]), argv[1:]
    runs = {(d, s): load(root / d / s / "metrics.json") for s in scenarios for d in DESIGNS}
    head = [f"{s}: {d}" for s in scenarios for d in DESIGNS]
    print("| changed plant, 12 V, --link sil | " + " | ".join(head) + " |")
    print("|---|" + "---:|" * len(head))
    for label, key, index, fmt in ROWS:
        cells = []
        for s in scenarios:
            for d in DESIGNS:
                value = runs[d, s][key]
                cells.append(fmt.format(value if index is None else value[index]))
        print(f"| {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
