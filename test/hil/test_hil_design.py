"""`--design ROBOT.toml`: the firmware built with another robot file's gains, in a build tree of
its own (omnitrack.hil.variants), against the same design built by mk/strong.mk with the
committed header, over LCM and SIL; built once, rebuilt when stale, refused when bad."""

import dataclasses
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hil_support import FIRMWARE, ROOT, SCENARIOS, hil_cli
from omnitrack import builddir
from omnitrack.hil import bench, variants

sys.path.insert(0, str(ROOT / "scripts"))
import compare_runs  # noqa: E402

STRONG = "gains/paper_robot_strong.toml"
STRONG_HEADER = "gains/paper_robot_strong_gains.h"
STRONG_SHA = hashlib.sha256((ROOT / STRONG).read_bytes()).hexdigest()
CIRCLE = SCENARIOS / "circle.toml"
SHORT = ["--duration", "2", "--seed", "5", "--quiet"]


def _run(out, *options):
    proc = hil_cli("run", CIRCLE, "--plant", "changed", "--out", out, *SHORT, *options)
    assert proc.returncode == 0, proc.stderr
    return proc


def _differ(a: Path, b: Path) -> bool:
    return compare_runs.actuators(a / "run.lcmlog") != compare_runs.actuators(b / "run.lcmlog")


@pytest.fixture(scope="module")
def strong():
    """The strong design's variant: the posix firmware and the plant with its SIL build."""
    return variants.prepare(STRONG, "posix", "lcm"), variants.prepare(STRONG, "posix", "sil")


@pytest.fixture(scope="module")
def runs(tmp_path_factory, strong):
    """2 s of the circle: the paper's design (the main build), the strong design by --design
    over LCM and SIL, and the strong design as mk/strong.mk builds it, by --firmware."""
    made = builddir.path("variants", "paper_robot_strong", "firmware", "posix", "omnitrack-fw")
    make = subprocess.run(
        ["make", "--no-print-directory", f"BUILD={builddir.build_dir()}", "DEPS_DONE=1", made],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert make.returncode == 0, make.stdout + make.stderr
    root = tmp_path_factory.mktemp("design")
    out = {name: root / name for name in ("paper", "design", "sil", "make")}
    _run(out["paper"])
    _run(out["design"], "--design", STRONG)
    _run(out["sil"], "--design", STRONG, "--link", "sil")
    _run(out["make"], "--firmware", made)
    return out


def test_a_design_runs_as_the_same_design_built_by_make_with_its_committed_header(runs):
    assert compare_runs.compare(runs["design"], runs["make"]) == []
    # the design took effect: the paper's design commands other duties
    assert _differ(runs["design"], runs["paper"])
    metrics = json.loads((runs["design"] / "metrics.json").read_text())
    assert metrics["design"] == {"robot_file": STRONG, "sha256": STRONG_SHA}
    paper = json.loads((runs["paper"] / "metrics.json").read_text())["design"]
    assert paper["robot_file"] == "gains/paper_robot.toml"
    assert paper["sha256"] == hashlib.sha256((ROOT / paper["robot_file"]).read_bytes()).hexdigest()


def test_log_metrics_replays_a_design_s_log_on_that_design_s_build(runs):
    """The log names the robot file its firmware carried (bench_info_t.robot_sha256): `log
    metrics` replays it on that design's build, and the target's bridges are the replay's."""
    for name in ("design", "make"):
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "omnitrack",
                "log",
                "metrics",
                "--json",
                runs[name] / "run.lcmlog",
            ],
            capture_output=True,
            text=True,
            timeout=300,
            cwd=ROOT,
        )
        assert proc.returncode == 0, proc.stderr
        got = json.loads(proc.stdout)
        assert got["back_to_back"]["differ"] == 0 and got["back_to_back"]["steps"] == 2000
        saved = json.loads((runs[name] / "metrics.json").read_text())
        assert got["mean_abs_error"] == saved["mean_abs_error"] and got["ok"]


def test_a_design_over_sil_gives_its_lcm_commands_and_metrics(runs, strong):
    assert compare_runs.compare(runs["sil"], runs["design"]) == []
    assert strong[1].plant.parent.parent == strong[1].directory  # the design's own plant
    assert not (runs["sil"] / "firmware.stderr.txt").exists()


def test_a_second_call_builds_nothing(tmp_path, runs, strong):
    exes = [strong[0].firmware, strong[1].plant, strong[0].directory / "gains" / variants.HEADER]
    before = [p.stat().st_mtime_ns for p in exes]
    proc = hil_cli(
        "run", CIRCLE, "--out", tmp_path, "--duration", "0.1", "--design", STRONG, "--link", "sil"
    )
    assert proc.returncode == 0, proc.stderr
    assert "building the firmware" not in proc.stdout
    # the header too is left as it is, its bytes being the same
    assert [p.stat().st_mtime_ns for p in exes] == before
    assert variants.prepare(STRONG, "posix", "lcm").firmware.stat().st_mtime_ns == before[0]
    assert [p.stat().st_mtime_ns for p in exes] == before


def _main_build_is_up_to_date() -> bool:
    main = [FIRMWARE, bench.plant_executable()]
    proc = subprocess.run(
        ["make", "-q", "--no-print-directory", f"BUILD={builddir.build_dir()}", "DEPS_DONE=1"]
        + [str(p) for p in main],
        cwd=ROOT,
        capture_output=True,
        timeout=120,
    )
    return proc.returncode == 0


def test_a_variant_built_against_other_generated_files_is_rebuilt_whole(strong):
    # make takes the main build's generated files as old (-o) and cannot see them change; the
    # variant's record of what it was built against can
    stamp = strong[0].directory / ".generated.sha256"
    real = stamp.read_text()
    stamp.write_text("0" * 64)
    built = []
    before = strong[0].firmware.stat().st_mtime_ns
    assert _main_build_is_up_to_date()
    again = variants.prepare(STRONG, "posix", "lcm", on_build=built.append)
    assert len(built) == 1 and again.firmware.stat().st_mtime_ns != before
    assert " -B " in again.log.read_text().splitlines()[0]
    assert stamp.read_text() == real
    # nothing of the main build was remade: its executables stay as the other tests run them
    assert _main_build_is_up_to_date()
    variants.prepare(STRONG, "posix", "lcm", on_build=built.append)
    assert len(built) == 1  # the record matches again: nothing to build


def test_table5_takes_the_design_for_its_four_runs(tmp_path, strong):
    proc = hil_cli("table5", "--out", tmp_path, "--duration", "0.5", "--design", STRONG, "--quiet")
    assert proc.returncode == 0, proc.stderr
    table = json.loads((tmp_path / "table5.json").read_text())
    assert table["gains"] == STRONG and table["firmware"] == str(strong[0].firmware)
    assert f"compiled with the gains of `{STRONG}`" in (tmp_path / "table5.md").read_text()
    for run in table["runs"]:
        metrics = json.loads(Path(run["metrics"]).read_text())
        assert metrics["design"] == {"robot_file": STRONG, "sha256": STRONG_SHA}


def _edited(path: Path, marker: str) -> Path:
    """The strong design with R ten times larger: other gains."""
    text = (ROOT / STRONG).read_text()
    old = "r_weight = [1.24e-5, 1.24e-5, 0.84e-5]"
    assert old in text
    text = text.replace(old, "r_weight = [1.24e-4, 1.24e-4, 0.84e-4]")
    path.write_text(f"# {marker}\n{text}")
    return path


def test_an_edited_robot_file_is_a_new_variant_built_once_for_two_concurrent_runs(
    tmp_path, runs, strong
):
    copy = tmp_path / "paper_robot_strong.toml"
    shutil.copyfile(ROOT / STRONG, copy)
    # the same bytes under the same name: the strong design's variant, built already
    same = variants.prepare(copy, "posix", "lcm")
    assert same.directory == strong[0].directory
    # one byte of difference (a comment naming this test's folder): a new variant
    edited = _edited(copy, str(tmp_path))
    sha = hashlib.sha256(edited.read_bytes()).hexdigest()
    vdir = variants.directory(str(edited), sha)
    assert not vdir.exists()
    try:
        cmd = [sys.executable, "-m", "omnitrack", "hil", "run", CIRCLE, "--plant", "changed"]
        cmd += ["--duration", "2", "--seed", "5", "--design", edited]
        procs = [
            subprocess.Popen(
                [*cmd, "--out", tmp_path / name],
                cwd=ROOT,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            for name in ("a", "b")
        ]
        outputs = [p.communicate(timeout=900) for p in procs]
        for p, (_, err) in zip(procs, outputs):
            assert p.returncode == 0, err
        # one of the two built it; the other waited for the lock and found it up to date
        assert sorted("building the firmware" in out for out, _ in outputs) == [False, True]
        assert compare_runs.compare(tmp_path / "a", tmp_path / "b") == []
        assert _differ(tmp_path / "a", runs["paper"])
        assert _differ(tmp_path / "a", runs["design"])
        metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())
        assert metrics["design"] == {"robot_file": str(edited), "sha256": sha}

        # stale: a header whose bytes are not the robot file's is generated again and the
        # firmware rebuilt, to the same commands
        header = vdir / "gains" / variants.HEADER
        exe = vdir / "firmware" / "posix" / "omnitrack-fw"
        built = exe.stat().st_mtime_ns
        header.write_text((ROOT / "gains" / "paper_robot_strong_gains.h").read_text())
        proc = hil_cli(
            "run",
            CIRCLE,
            "--plant",
            "changed",
            "--out",
            tmp_path / "c",
            *SHORT[:4],
            "--design",
            edited,
        )
        assert proc.returncode == 0, proc.stderr
        assert "building the firmware" in proc.stdout
        assert exe.stat().st_mtime_ns > built
        assert compare_runs.compare(tmp_path / "a", tmp_path / "c") == []
    finally:
        shutil.rmtree(vdir, ignore_errors=True)


def _gains_check_error(robot: Path) -> str:
    proc = subprocess.run(
        # a header that reads, so that the robot file's own error is the one reported
        [sys.executable, "-m", "omnitrack", "gains", "check", robot, ROOT / STRONG_HEADER],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 2
    return proc.stderr.strip()


@pytest.mark.parametrize(
    "old, new",
    [
        ("gamma = 1.0", "gamma = 1.0 1.0"),  # does not load: not TOML
        ("gamma = 1.0", "gamma = 1000.0"),  # 2 R^-1 - gamma^2 I is not positive definite
        # loads, but its closed loop is too fast for the 1 ms period: refused by the gains checks
        ("r_weight = [1.24e-5, 1.24e-5, 0.84e-5]", "r_weight = [1e-12, 1e-12, 1e-12]"),
    ],
)
def test_a_bad_robot_file_is_refused_in_one_line_as_gains_check_refuses_it(tmp_path, old, new):
    text = (ROOT / STRONG).read_text()
    assert old in text
    bad = tmp_path / "bad_robot.toml"
    bad.write_text(text.replace(old, new))
    proc = hil_cli("run", CIRCLE, "--out", tmp_path / "o", "--design", bad, "--duration", "0.1")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [_gains_check_error(bad)]
    assert not (tmp_path / "o").exists()
    assert not list(builddir.path("variants").glob("bad_robot-*"))


def test_a_failed_build_is_one_line_naming_the_robot_file_and_the_log(tmp_path):
    robot = _edited(tmp_path / "unbuildable.toml", str(tmp_path))
    sha = hashlib.sha256(robot.read_bytes()).hexdigest()
    vdir = variants.directory(str(robot), sha)
    try:
        vdir.mkdir(parents=True)
        (vdir / "firmware").write_text("a file where the build makes a folder")
        proc = hil_cli("run", CIRCLE, "--out", tmp_path / "o", "--design", robot, "--quiet")
        assert proc.returncode == 1
        log = vdir / variants.LOG
        assert proc.stderr.strip().splitlines() == [
            f"error: {robot}: the build of its firmware failed (make exit 2); see {log}"
        ]
        assert "firmware" in log.read_text()
        assert not (tmp_path / "o").exists()
    finally:
        shutil.rmtree(vdir, ignore_errors=True)


@pytest.mark.parametrize(
    "options, expect",
    [
        (["--firmware", "build/firmware/posix/omnitrack-fw"], "not with --firmware"),
        (["--target", "standin"], "not of --target standin"),
        (["--target", "qemu", "--link", "sil"], "inside the plant"),
    ],
)
def test_a_design_is_refused_where_it_cannot_apply(tmp_path, options, expect):
    proc = hil_cli("run", CIRCLE, "--out", tmp_path, "--design", STRONG, *options)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and expect in proc.stderr


def test_a_design_at_another_control_period_than_the_scenarios_robot_is_refused(tmp_path):
    text = (ROOT / STRONG).read_text()
    assert "control_period_s = 0.001" in text
    robot = tmp_path / "slow_robot.toml"
    robot.write_text(text.replace("control_period_s = 0.001", "control_period_s = 0.002"))
    proc = hil_cli("run", CIRCLE, "--out", tmp_path / "o", "--design", robot, "--quiet")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"error: {robot}: control_period_s = 0.002, but the scenario {CIRCLE} runs its robot "
        "gains/paper_robot.toml at 0.001"
    ]
    assert not list(builddir.path("variants").glob("slow_robot-*"))


def test_a_campaign_runs_its_design_and_names_it_in_each_row(tmp_path, strong):
    from omnitrack.campaign import engine
    from omnitrack.campaign.spec import load_campaign

    path = tmp_path / "c.toml"
    path.write_text(
        "[campaign]\n"
        'name = "design"\nseed = 3\nruns = 1\n'
        'scenarios = ["hil/scenarios/circle.toml"]\ncontrollers = ["robust"]\n'
        f'plant = "changed"\nduration_s = 1.0\nlink = "sil"\ndesign = "{STRONG}"\n'
    )
    campaign = load_campaign(path)
    (row,) = engine.run(campaign, tmp_path / "out", workers=1).rows
    assert row["status"] == "ok", row["message"]
    assert (row["design"], row["design_sha256"]) == (STRONG, STRONG_SHA)
    assert (row["m.design.robot_file"], row["m.design.sha256"]) == (STRONG, STRONG_SHA)
    assert f"--design {STRONG}" in engine.reproduce_command(row)
    # the same draw on the build's own firmware, into the same folder: another run, which runs
    # the paper's design, and the campaign's rows hold it alone
    plain = dataclasses.replace(campaign, design=None)
    (other,) = engine.run(plain, tmp_path / "out", workers=1).rows
    assert other["run_id"] != row["run_id"] and other["design"] is None
    assert other["m.design.robot_file"] == "gains/paper_robot.toml"
    assert other["m.mean_abs_error.x"] != row["m.mean_abs_error.x"]
