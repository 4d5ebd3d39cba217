#!/usr/bin/env bash
# The main job: design the default robot's gains, then run the paper's design and the tuned one
# with time scaling on the same scenario, and show both.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
mkdir -p build/demo
echo "== gain design: gains/paper_robot.toml"
$PY -m omnitrack gains build gains/paper_robot.toml -o build/demo/paper_robot_gains.h \
    --report build/demo/paper_robot_report.json

echo
echo "== closed loop: rose-feasible, changed plant, 12 V, firmware in the loop: the paper's design"
$PY -m omnitrack hil run hil/scenarios/rose-feasible.toml --controller robust --plant changed \
    --out build/demo/rose-feasible
echo
echo "== the same run: the tuned design (gains/paper_robot_tuned.toml) with time scaling"
$PY -m omnitrack hil run hil/scenarios/rose-feasible.toml --controller robust --plant changed \
    --design gains/paper_robot_tuned.toml --time-scaling --out build/demo/rose-feasible-tuned
echo
$PY -m omnitrack log compare build/demo/rose-feasible/run.lcmlog \
    build/demo/rose-feasible-tuned/run.lcmlog --labels "paper's design,tuned + time scaling" \
    -o build/demo/overlay.png > /dev/null
echo "== what differs (build/demo/*/metrics.json)"
$PY scripts/demo_summary.py build/demo/rose-feasible/metrics.json \
    build/demo/rose-feasible-tuned/metrics.json
echo "plots: $(pwd)/build/demo/overlay.png, $(pwd)/build/demo/rose-feasible*/tracking.png"
