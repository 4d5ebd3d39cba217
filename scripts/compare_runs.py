"""Compares two sets of bench runs, run by run: the metrics.json keys both sides have, equal
except the link's facts (its section `link`, and realtime_factor of a revision from before it),
and the commands of run.lcmlog's ACTUATORS byte for byte, in order:
every field but the type's fingerprint and the session, which each run draws at random (a
revision from before sessions has neither the field nor its fingerprint).

usage: compare_runs.py DIR_A DIR_B
Each DIR holds one sub-folder per run (as written by `omnitrack hil run --out` or `hil table5`);
the runs are paired by their relative path. Exit 0 if every pair agrees, 1 if one differs, 2 for
bad input. A run that exists on one side only is a difference.
"""

import json
import sys
from pathlib import Path

import lcm

IGNORED = {"realtime_factor", "link"}


def runs(root: Path) -> dict:
    return {p.parent.relative_to(root): p.parent for p in sorted(root.rglob("metrics.json"))}


# actuators_t: fingerprint 8, utime 8, [session 8,] seq 4, duty 12, compare 12, direction 3, status 4
WITHOUT_SESSION = 8 + 8 + 4 + 12 + 12 + 3 + 4
WITH_SESSION = WITHOUT_SESSION + 8


def command(data: bytes) -> bytes:
    if len(data) == WITH_SESSION:
        return data[8:16] + data[24:]
    if len(data) == WITHOUT_SESSION:
        return data[8:]
    raise ValueError(f"an ACTUATORS message of {len(data)} bytes")


def actuators(log: Path) -> list:
    events = lcm.EventLog(str(log), "r")
    try:
        return [command(e.data) for e in events if e.channel.endswith("ACTUATORS")]
    finally:
        events.close()


def compare(a: Path, b: Path) -> list:
    why = []
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (a, b))
    # A key only one side has is a metric added or removed between the revisions, not a result.
    for key in sorted((set(ma) & set(mb)) - IGNORED):
        if ma.get(key) != mb.get(key):
            why.append(f"metrics.json {key}: {ma.get(key)!r} != {mb.get(key)!r}")
    pa, pb = actuators(a / "run.lcmlog"), actuators(b / "run.lcmlog")
    if not pa:
        why.append("no ACTUATORS in the log: nothing to compare")
    if pa != pb:
        first = next((k for k, (x, y) in enumerate(zip(pa, pb)) if x != y), min(len(pa), len(pb)))
        why.append(
            f"ACTUATORS differ: {len(pa)} vs {len(pb)} messages, first difference at #{first}"
        )
    return why


def main(argv) -> int:
    if len(argv) != 3:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    left, right = Path(argv[1]), Path(argv[2])
    for d in (left, right):
        if not d.is_dir():
            print(f"error: {d}: not a folder", file=sys.stderr)
            return 2
    ra, rb = runs(left), runs(right)
    if not ra:
        print(f"error: {left}: no runs (no metrics.json below it)", file=sys.stderr)
        return 2
    bad = 0
    for name in sorted(set(ra) | set(rb)):
        if name not in ra or name not in rb:
            print(f"DIFF {name}: only in {left if name in ra else right}")
            bad += 1
            continue
        try:
            why = compare(ra[name], rb[name])
        except (OSError, ValueError) as exc:
            why = [f"unreadable: {exc}"]
        n = len(actuators(ra[name] / "run.lcmlog")) if not why else 0
        print(
            f"{'same' if not why else 'DIFF'} {name}" + (f" ({n} ACTUATORS identical)" if n else "")
        )
        for line in why:
            print(f"    {line}")
        bad += bool(why)
    print(f"{len(set(ra) | set(rb)) - bad} same, {bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
