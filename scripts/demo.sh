#!/usr/bin/env bash
# The main job: design the default robot's gains; run the paper's design, and the tuned one with
# reactive time scaling, on the rose; identify the loaded robot from an excitation run, plan the
# rose's timing for it (the minimum time, and the least energy at 1.5 times it), and run the
# design for planned runs on the identified robot along each plan; show them side by side.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
OUT=build/demo
mkdir -p $OUT
RUN=(hil run hil/scenarios/rose-feasible.toml --controller robust --plant changed --link sil)
echo "== gain design: gains/paper_robot.toml"
$PY -m omnitrack gains build gains/paper_robot.toml -o $OUT/paper_robot_gains.h \
    --report $OUT/paper_robot_report.json

echo
echo "== 1. rose-feasible, changed plant, 12 V, the firmware in the loop: the paper's design"
$PY -m omnitrack "${RUN[@]}" --out $OUT/rose-feasible
echo
echo "== 2. the same: the tuned design (gains/paper_robot_tuned.toml) with reactive time scaling"
$PY -m omnitrack "${RUN[@]}" --design gains/paper_robot_tuned.toml --time-scaling \
    --out $OUT/rose-feasible-tuned
echo
echo "== 3a. identify the loaded robot from an excitation run (hil/scenarios/identify.toml)"
$PY -m omnitrack hil run hil/scenarios/identify.toml --plant changed --link sil --quiet \
    --out $OUT/identify-run
$PY -m omnitrack identify $OUT/identify-run --robot gains/paper_robot_planned.toml \
    -o $OUT/identified.toml
echo "== 3b. plan the rose's timing for the identified robot (and the front of energy against time)"
$PY -m omnitrack path plan hil/scenarios/rose-feasible.toml --robot $OUT/identified.toml \
    --front --out $OUT/plan-rose
echo "== 3c. the design for planned runs (gains/paper_robot_planned.toml) on the identified robot, along the plan"
$PY -m omnitrack "${RUN[@]}" --design $OUT/identified.toml --plan $OUT/plan-rose \
    --out $OUT/rose-feasible-planned
echo "== 3d. the same along the least-energy plan at 1.5 times the plan's minimum time"
ENERGY_S=$($PY -c "import json, sys; print(repr(1.5 * json.load(open(sys.argv[1]))['duration_s']))" \
    $OUT/plan-rose/plan.json)
$PY -m omnitrack path plan hil/scenarios/rose-feasible.toml --robot $OUT/identified.toml \
    --objective energy --duration "$ENERGY_S" --out $OUT/plan-rose-energy
$PY -m omnitrack "${RUN[@]}" --design $OUT/identified.toml --plan $OUT/plan-rose-energy \
    --out $OUT/rose-feasible-energy
echo
$PY -m omnitrack log compare $OUT/rose-feasible/run.lcmlog $OUT/rose-feasible-tuned/run.lcmlog \
    $OUT/rose-feasible-planned/run.lcmlog $OUT/rose-feasible-energy/run.lcmlog \
    --labels "paper's design,tuned + reactive time scaling,identified + time plan,identified + energy plan" \
    -o $OUT/overlay.png > /dev/null
echo "== side by side (build/demo/*/metrics.json)"
$PY scripts/demo_summary.py --front $OUT/plan-rose --png $OUT/front.png \
    "paper's design=$OUT/rose-feasible/metrics.json" \
    "tuned + reactive time scaling=$OUT/rose-feasible-tuned/metrics.json" \
    "identified + time plan=$OUT/rose-feasible-planned/metrics.json" \
    "identified + energy plan=$OUT/rose-feasible-energy/metrics.json"
echo "plots: $(pwd)/$OUT/overlay.png, $(pwd)/$OUT/front.png, $(pwd)/$OUT/plan-rose/plan.png"
