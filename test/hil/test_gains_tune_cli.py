"""`omnitrack gains tune` end to end on a small box (2 s of the circle, two draws): candidates
refused by the gains checks, the others judged by SIL campaigns with their own firmware, the
choice under the constraints, and its files checked by the gains pipeline itself."""

import csv
import hashlib
import json
import subprocess
import sys

import pytest

from hil_support import ROOT

BOX = (ROOT / "hil" / "campaigns" / "tune-box.toml").read_text()


def _box(tmp_path):
    text = BOX.replace(
        'scenarios = ["hil/scenarios/rose-feasible-onpath.toml", "hil/scenarios/circle.toml"]',
        'scenarios = ["hil/scenarios/circle.toml"]\nduration_s = 2.0',
    )
    assert text != BOX
    path = tmp_path / "box.toml"
    path.write_text(text)
    return path


def _omnitrack(*args, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_tune_chooses_the_least_error_within_the_constraints(tmp_path, target):
    if target != "posix":
        pytest.skip("tune runs SIL campaigns of the posix build")
    out = tmp_path / "tune"
    common = ["gains", "tune", "gains/paper_robot.toml", "--uncertainty", _box(tmp_path)]
    common += ["--r-scales", "1,1e-3,1e-8", "--draws", "2", "--workers", "2"]
    proc = _omnitrack(*common, "--out", out, "--max-saturated", "1")
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader((out / "pareto.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "ok", "refused"]
    assert "sampled loop is unstable" in rows[2]["reason"]
    ok = [r for r in rows if r["status"] == "ok"]
    best = min(ok, key=lambda r: float(r["error_p95_m"]))
    assert [r["chosen"] for r in rows] == ["1" if r is best else "0" for r in rows]
    # each candidate's error is its own campaign's, whose runs ran its own firmware
    for r in ok:
        summary = json.loads(
            (out / "campaigns" / f"paper_robot_{r['name']}" / "summary.json").read_text()
        )
        runs = summary["controllers"]["robust"]
        assert runs["runs"] == 2 and runs["ok"] == 2
    assert float(ok[0]["error_p95_m"]) != float(ok[1]["error_p95_m"])
    # the chosen design passes the pipeline's own check against its header
    check = _omnitrack("gains", "check", out / "chosen.toml", out / "chosen_gains.h")
    assert check.returncode == 0, check.stderr
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["chosen"] == f"paper_robot_{best['name']}"
    for entry in prov["candidates"].values():
        assert hashlib.sha256(open(entry["file"], "rb").read()).hexdigest() == entry["sha256"]
    assert prov["uncertainty_sha256"] == hashlib.sha256(_box(tmp_path).read_bytes()).hexdigest()
    assert prov["recheck"]["stable"] and prov["recheck"]["quantisation_shift"] < 1e-6
    assert "r_weight" in (out / "diff.txt").read_text()
    assert (out / "pareto.png").stat().st_size > 0

    # a constraint no candidate meets: the front is still written, and the run fails (one
    # candidate of the above, whose firmware is built already, and one draw are enough)
    one = ["gains", "tune", "gains/paper_robot.toml", "--uncertainty", _box(tmp_path)]
    one += ["--r-scales", "1", "--draws", "1", "--workers", "1"]
    proc = _omnitrack(*one, "--out", tmp_path / "none", "--max-saturated", "0.01")
    assert proc.returncode == 1
    assert "no candidate meets the constraints" in proc.stderr
    assert (tmp_path / "none" / "pareto.csv").exists()
    assert not (tmp_path / "none" / "chosen.toml").exists()


@pytest.mark.parametrize(
    "args,cause",
    [
        (["--gamma-fracs", "1.5"], "gamma fraction: must be a number in (0, 1)"),
        (["--r-scales", "1,x"], "not a comma-separated list of numbers"),
        (["--r-scales", "0"], "must be finite numbers > 0"),
        (["--max-saturated", "2"], "must be a fraction in (0, 1]"),
        (["--max-time-lag", "-0.1"], "--max-time-lag"),
        (["--draws", "0"], "must be a positive integer"),
    ],
)
def test_bad_tune_options_are_refused_in_one_line(tmp_path, args, cause):
    proc = _omnitrack(
        "gains",
        "tune",
        "gains/paper_robot.toml",
        "--uncertainty",
        _box(tmp_path),
        "--out",
        tmp_path / "o",
        *args,
        timeout=120,
    )
    assert proc.returncode == 2
    assert cause in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()


def test_a_missing_box_is_refused_in_one_line(tmp_path):
    proc = _omnitrack(
        "gains",
        "tune",
        "gains/paper_robot.toml",
        "--uncertainty",
        tmp_path / "nope.toml",
        "--out",
        tmp_path / "o",
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"error: {tmp_path / 'nope.toml'}: cannot read: No such file or directory"
    ]
