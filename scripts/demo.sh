#!/usr/bin/env bash
# The main job: design the default robot's gains and print the summary.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
mkdir -p build/demo
echo "== gain design: gains/paper_robot.toml"
$PY -m omnitrack gains build gains/paper_robot.toml -o build/demo/paper_robot_gains.h \
    --report build/demo/paper_robot_report.json
