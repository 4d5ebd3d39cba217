#!/usr/bin/env bash
# The main job: design the default robot's gains and print the summary.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
mkdir -p build/demo
echo "== gain design: gains/paper_robot.toml"
$PY -m omnitrack gains build gains/paper_robot.toml -o build/demo/paper_robot_gains.h \
    --report build/demo/paper_robot_report.json

echo
echo "== closed loop: rose-feasible, robust controller, changed plant, firmware in the loop"
$PY -m omnitrack hil run hil/scenarios/rose-feasible.toml --controller robust --plant changed \
    --out build/demo/rose-feasible
echo
echo "metrics (build/demo/rose-feasible/metrics.json):"
cat build/demo/rose-feasible/metrics.json
echo "plot: $(pwd)/build/demo/rose-feasible/tracking.png"
