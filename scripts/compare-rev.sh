#!/usr/bin/env bash
# usage: scripts/compare-rev.sh REV
# Shows that this tree behaves as revision REV does: builds REV in a worktree under
# build/compare/, runs the six scenarios (robust and non-robust) and `hil table5` with REV's code
# and with this tree's, and compares them run by run (scripts/compare_runs.py): metrics.json equal
# except realtime_factor, ACTUATORS payloads byte for byte. `make compare-rev REV=...` runs it.
set -euo pipefail
cd "$(dirname "$0")/.."
rev=${1:?usage: scripts/compare-rev.sh REV}
sha=$(git rev-parse --verify --quiet "$rev^{commit}") || { echo "error: $rev: not a revision" >&2; exit 2; }
here=$(pwd)
out=build/compare/$sha
tree=$out/tree
PY=$here/.venv/bin/python

if [ ! -d "$tree" ]; then
    mkdir -p "$out"
    git worktree add -q --detach "$tree" "$sha"
fi
# REV's build uses this tree's pinned .venv; its own Python package comes first on the path.
mkdir -p "$tree/.venv"
for d in bin lib include pyvenv.cfg; do [ -e "$tree/.venv/$d" ] || ln -s "$here/.venv/$d" "$tree/.venv/$d"; done
touch "$tree/.venv/.installed"
echo "== building $rev ($sha) in $tree"
PYTHONPATH=$here/$tree/host make -C "$tree" --no-print-directory all > "$out/build.log" 2>&1 \
    || { tail -20 "$out/build.log"; echo "error: $rev does not build" >&2; exit 1; }

runs() {   # runs SIDE CHECKOUT
    local side=$1 co=$2
    rm -rf "$out/$side" && mkdir -p "$out/$side"
    for s in hil/scenarios/*.toml; do
        local n; n=$(basename "$s" .toml)
        for c in robust nonrobust; do
            (cd "$co" && PYTHONPATH=$co/host $PY -m omnitrack hil run "$s" --controller $c \
                --out "$here/$out/$side/$n-$c" --quiet) > "$out/$side/$n-$c.txt" 2>&1 || true
        done
    done
    (cd "$co" && PYTHONPATH=$co/host $PY -m omnitrack hil table5 --out "$here/$out/$side/table5" --quiet) \
        > "$out/$side/table5.txt" 2>&1 || true
}
echo "== running $rev"
runs base "$here/$tree"
echo "== running this tree"
runs this "$here"
$PY scripts/compare_runs.py "$out/base" "$out/this"
