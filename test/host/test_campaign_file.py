"""Campaign files: every field checked (one line naming the cause, exit 2), and the same file
always giving the same runs, the first N draws whatever the number of runs."""

import hashlib
import math
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from host_support import ROOT
from omnitrack.campaign.spec import load_campaign
from omnitrack.errors import InputError
from omnitrack.messages import run_fields

GOOD = """
[campaign]
name = "t"
seed = 7
runs = 5
scenarios = ["hil/scenarios/circle.toml"]
controllers = ["robust", "nonrobust"]
duration_s = 1.0

[vary.load_mass_kg]
dist = "uniform"
low = 0.0
high = 40.0

[vary.coulomb_friction_n]
dist = "normal"
mean = 0.2
std = 0.05
low = 0.0

[vary.encoder_noise_counts]
dist = "choice"
values = [0, 1]

[start_pose.dx_m]
dist = "normal"
mean = 0.0
std = 0.01
"""


def _write(tmp_path, text):
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


@pytest.fixture(autouse=True)
def _at_root(monkeypatch):
    monkeypatch.chdir(ROOT)


def test_the_same_file_gives_the_same_runs_and_n_draws_are_a_prefix(tmp_path):
    c = load_campaign(_write(tmp_path, GOOD))
    runs = c.expand()
    assert len(runs) == 5 * 2
    assert [r.run_id for r in runs] == [r.run_id for r in load_campaign(c.path).expand()]
    assert [r.run_id for r in c.expand(2)] == [r.run_id for r in runs[:4]]
    assert len({r.run_id for r in runs}) == 10
    # the two controllers of a draw meet the same plant, seed and start pose
    a, b = runs[0], runs[1]
    assert (a.controller, b.controller) == ("robust", "nonrobust")
    assert (a.overrides, a.seed, a.start_pose) == (b.overrides, b.seed, b.start_pose)
    assert runs[0].overrides != runs[2].overrides
    for r in runs:
        assert 0 <= r.overrides["load_mass_kg"] <= 40
        assert len(r.overrides["coulomb_friction_n"]) == 3
        assert min(r.overrides["coulomb_friction_n"]) >= 0
        assert r.overrides["encoder_noise_counts"] in (0.0, 1.0)
        assert r.start_pose[1:] == [0.0, 0.0]
    other = load_campaign(_write(tmp_path, GOOD.replace("seed = 7", "seed = 8")))
    assert other.expand()[0].overrides != runs[0].overrides


BAD = [
    ("seed = 7", "seed = -1", "campaign.seed: must be an integer"),
    ("seed = 7", "seed = 7\nwho = 1", "campaign.who: unknown field"),
    ("runs = 5", "runs = 0", "campaign.runs: must be an integer in 1.."),
    ('["hil/scenarios/circle.toml"]', '["nope.toml"]', "campaign.scenarios: nope.toml: cannot"),
    ('controllers = ["robust", "nonrobust"]', 'controllers = ["pid"]', "campaign.controllers"),
    ("duration_s = 1.0", "duration_s = 0", "campaign.duration_s: must be > 0"),
    (
        "duration_s = 1.0",
        'duration_s = 1.0\nlink = "udp"',
        "campaign.link: must be one of sil, lcm",
    ),
    ("duration_s = 1.0", "duration_s = 1.0\nkeep_logs = 1", "campaign.keep_logs: must be true or"),
    ("duration_s = 1.0", 'duration_s = 1.0\ntime_scaling = "on"', "campaign.time_scaling: must be"),
    ("duration_s = 1.0", "duration_s = 1.0\nlimits = 3", "campaign.limits: must be a table"),
    (
        "duration_s = 1.0",
        "duration_s = 1.0\nlimits = { speed = 1.0 }",
        "campaign.limits.speed: not a metric with a limit",
    ),
    (
        "duration_s = 1.0",
        'duration_s = 1.0\nlimits = { saturated_fraction = "low" }',
        "campaign.limits.saturated_fraction: must be a finite number",
    ),
    ("duration_s = 1.0", 'duration_s = 1.0\nplant = "heavy"', "campaign.plant: "),
    ("duration_s = 1.0", "duration_s = 1.0\npass = 1", "campaign.pass: must be a table"),
    ("duration_s = 1.0", "duration_s = 1.0\npass = {}", "campaign.pass: must be a table"),
    (
        "duration_s = 1.0",
        "duration_s = 1.0\npass = { pid = 0.5 }",
        "campaign.pass.pid: not a controller of the campaign (robust, nonrobust)",
    ),
    (
        "duration_s = 1.0",
        "duration_s = 1.0\npass = { robust = 1.5 }",
        "campaign.pass.robust: must be a fraction in (0, 1], got 1.5",
    ),
    (
        "duration_s = 1.0",
        'duration_s = 1.0\npass = { robust = "all" }',
        "campaign.pass.robust: must be a finite number",
    ),
    ("[vary.load_mass_kg]", "[vary.mass]", "vary.mass: not a parameter to vary"),
    ('dist = "uniform"', 'dist = "beta"', "vary.load_mass_kg.dist: must be one of"),
    ("high = 40.0", "high = -1.0", "vary.load_mass_kg: low must be below high"),
    ("low = 0.0\nhigh = 40.0", "low = -5.0\nhigh = 40.0", "vary.load_mass_kg.low: must be at"),
    ("std = 0.05", "std = 0.0", "vary.coulomb_friction_n.std: must be > 0"),
    ("std = 0.05\nlow = 0.0", "std = 0.05", "vary.coulomb_friction_n.low: must be given"),
    (
        "mean = 0.0\nstd = 0.01",
        "mean = 0.0\nstd = 1e6",
        "start_pose.dx_m.low: must be given: mean - 10 std is below the range",
    ),
    (
        "mean = 0.0\nstd = 0.01",
        "mean = 0.0\nstd = 1e6\nlow = -0.1",
        "start_pose.dx_m.high: must be given: mean + 10 std is above the range",
    ),
    ("values = [0, 1]", "values = []", "vary.encoder_noise_counts.values: must be a non-empty"),
    ("values = [0, 1]", 'values = ["a"]', "vary.encoder_noise_counts.values: must be a finite"),
    ("[start_pose.dx_m]", "[start_pose.dz_m]", "start_pose.dz_m: unknown axis"),
    ("mean = 0.0\nstd = 0.01", "mean = 0.0\nstd = 0.01\nscale = 2", "start_pose.dx_m.scale: not"),
    ("[campaign]", "[campaing]\n[campaign]", "campaing: unknown table"),
    ("duration_s = 1.0", "duration_s = 1.0\ndesign = 3", "campaign.design: must be a robot file"),
    (
        "duration_s = 1.0",
        'duration_s = 1.0\ndesign = "nope.toml"',
        "campaign.design: nope.toml: cannot read",
    ),
    ("runs = 5", "runs = 5 5", "not valid TOML"),
]


@pytest.mark.parametrize("old,new,expect", BAD, ids=[b[2][:40] for b in BAD])
def test_a_bad_field_is_named(tmp_path, old, new, expect):
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(InputError) as info:
        load_campaign(path)
    assert expect in str(info.value)
    assert "\n" not in str(info.value)


def test_the_command_refuses_a_bad_file_in_one_line_with_status_2(tmp_path):
    path = _write(tmp_path, GOOD.replace("runs = 5", "runs = 1.5"))
    proc = subprocess.run(
        [sys.executable, "-m", "omnitrack", "campaign", "run", path, "--out", tmp_path / "o"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"error: {path}: campaign.runs: must be an integer in 1..1000000, got 1.5"
    ]
    assert not (tmp_path / "o").exists()


def test_the_design_is_part_of_each_runs_identity(tmp_path):
    """Two designs over one folder never share a run; without one, a run's parameters are
    those it had before designs could be named."""
    plain = load_campaign(_write(tmp_path, GOOD)).expand()
    strong_file = "gains/paper_robot_strong.toml"
    with_design = GOOD.replace("duration_s = 1.0", f'duration_s = 1.0\ndesign = "{strong_file}"')
    strong = load_campaign(_write(tmp_path, with_design)).expand()
    paper = load_campaign(_write(tmp_path, GOOD)).with_design("gains/paper_robot.toml").expand()
    ids = [{r.run_id for r in runs} for runs in (plain, strong, paper)]
    assert all(len(i) == 10 for i in ids)
    assert not (ids[0] & ids[1]) and not (ids[0] & ids[2]) and not (ids[1] & ids[2])
    assert all("design" not in r.params() for r in plain)
    sha = hashlib.sha256((ROOT / strong_file).read_bytes()).hexdigest()
    assert {(r.params()["design"], r.params()["design_sha256"]) for r in strong} == {
        (strong_file, sha)
    }
    # the same draws, whatever the design
    assert [r.overrides for r in strong] == [r.overrides for r in plain]
    # --design replaces the file's own
    again = load_campaign(_write(tmp_path, with_design)).with_design("gains/paper_robot.toml")
    assert [r.run_id for r in again.expand()] == [r.run_id for r in paper]
    with pytest.raises(InputError, match="nope.toml: cannot read"):
        load_campaign(_write(tmp_path, GOOD)).with_design("nope.toml")


def test_the_link_is_sil_unless_named_and_logs_are_not_kept(tmp_path):
    c = load_campaign(_write(tmp_path, GOOD))
    assert (c.link, c.keep_logs, c.limits) == ("sil", False, {})
    assert {r.link for r in c.expand()} == {"sil"}
    named = GOOD.replace("duration_s = 1.0", 'duration_s = 1.0\nlink = "qemu"\nkeep_logs = true')
    c = load_campaign(_write(tmp_path, named))
    assert (c.link, c.keep_logs) == ("qemu", True)


def _row(run_id, controller, status, error, **extra):
    return {
        "run_id": run_id,
        "index": 0,
        "scenario": "hil/scenarios/circle.toml",
        "controller": controller,
        "plant": "changed",
        "seed": 3,
        "duration_s": None,
        "link": "sil",
        "status": status,
        "lost": 0,
        "m.mean_position_error_m": error,
        **extra,
    }


def test_the_summary_counts_runs_within_the_limits_and_ranks_the_worst():
    from omnitrack.campaign import engine

    rows = [
        _row("a", "robust", "ok", 0.004, **{"m.saturated_fraction": 0.1}),
        _row("b", "robust", "ok", 0.006, **{"m.saturated_fraction": 0.1}),
        _row("c", "robust", "ok", 0.002, **{"m.saturated_fraction": 0.5}),  # saturates too much
        _row("d", "robust", "failed", 0.001, **{"m.saturated_fraction": 0.0}),  # not ok
        _row("e", "robust", "ok", float("nan"), **{"m.saturated_fraction": 0.0}),
        _row("f", "robust", "timeout", None),
    ]
    limits = {"mean_position_error_m": 0.005, "saturated_fraction": 0.2}
    entry = engine.summarize(rows, limits)["controllers"]["robust"]
    assert entry["within_limits"] == pytest.approx(1 / 6)  # only a
    assert engine.summarize(rows)["controllers"]["robust"]["within_limits"] == 4 / 6
    # no error (ended first) or a non-finite one ranks above every finite error
    assert [w["run_id"] for w in entry["worst"]] == ["e", "f", "b", "a", "c"]
    assert "within the limits (mean_position_error_m <= 0.005" in engine.render(
        engine.summarize(rows, limits)
    )


def test_a_campaign_passes_when_its_judged_controllers_have_their_share_of_runs_ok(tmp_path):
    from omnitrack.campaign import engine

    rows = [_row(str(i), "robust", "ok" if i else "failed", 0.1) for i in range(100)]
    rows += [_row(f"n{i}", "nonrobust", "failed", 1.0) for i in range(10)]
    summary = engine.summarize(rows)
    held = engine.campaign_verdict(summary, {"robust": 0.99})
    assert held["held"] and held["reference"] == ["nonrobust"]
    assert held["judged"]["robust"] == {
        "runs": 100,
        "ok": 99,
        "least_fraction_ok": 0.99,
        "held": True,
    }
    assert not engine.campaign_verdict(summary, {"robust": 1.0})["held"]
    assert not engine.campaign_verdict(summary, {"robust": 0.99, "nonrobust": 0.5})["held"]
    assert engine.verdict_lines(held) == [
        "robust: 99 of 100 runs ok, at least 99 % needed: held",
        "nonrobust: a reference, not judged",
    ]
    # no [campaign.pass]: every run of every controller must be ok
    c = load_campaign(_write(tmp_path, GOOD))
    assert c.must_pass == {"robust": 1.0, "nonrobust": 1.0}


def test_a_worst_runs_command_reads_back_as_that_run():
    from omnitrack import cli
    from omnitrack.campaign import engine

    row = _row("r1", "nonrobust", "ok", 0.01, duration_s=2.5)
    row.update(
        {
            "p.load_mass_kg": 12.345678901234567,
            "p.coulomb_friction_n.0": 0.1,
            "p.coulomb_friction_n.1": 0.2,
            "p.coulomb_friction_n.2": 1 / 3,
            "p.start_x": -0.012345678901234567,
            "p.start_y": 1e-17,
            "p.start_theta": -3.0,
        }
    )
    words = shlex.split(engine.reproduce_command(row))
    assert words[0] == "omnitrack"
    args = cli.build_parser().parse_args(words[1:])
    assert (args.scenario, args.controller, args.plant, args.seed) == (
        "hil/scenarios/circle.toml",
        "nonrobust",
        "changed",
        3,
    )
    assert args.duration == 2.5 and args.transport == "sil"
    assert dict(args.overrides) == {
        "load_mass_kg": 12.345678901234567,
        "coulomb_friction_n": [0.1, 0.2, 1 / 3],
    }
    assert args.start_pose == (-0.012345678901234567, 1e-17, -3.0)  # every bit
    assert args.design is None
    row["design"] = "gains/paper_robot_strong.toml"
    words = shlex.split(engine.reproduce_command(row))
    assert cli.build_parser().parse_args(words[1:]).design == "gains/paper_robot_strong.toml"


def test_time_scaling_names_its_runs_only_when_the_campaign_sets_it(tmp_path):
    from omnitrack import cli
    from omnitrack.campaign import engine

    plain = load_campaign(_write(tmp_path, GOOD)).expand()
    assert all(r.options == {} and "time_scaling" not in r.params() for r in plain)
    on = GOOD.replace("duration_s = 1.0", "duration_s = 1.0\ntime_scaling = true")
    scaled = load_campaign(_write(tmp_path, on)).expand()
    assert all(r.options == {"time_scaling": True} for r in scaled)
    # the same draws, other runs: resume never mixes them
    assert [r.overrides for r in scaled] == [r.overrides for r in plain]
    assert not {r.run_id for r in scaled} & {r.run_id for r in plain}
    row = _row("r", "robust", "ok", 0.01, time_scaling=True)
    args = cli.build_parser().parse_args(shlex.split(engine.reproduce_command(row))[1:])
    assert run_fields.from_args(args) == {"time_scaling": True}
    row["time_scaling"] = False
    args = cli.build_parser().parse_args(shlex.split(engine.reproduce_command(row))[1:])
    assert run_fields.from_args(args) == {"time_scaling": False}


def test_the_shipped_smoke_campaign_loads():
    c = load_campaign(ROOT / "hil" / "campaigns" / "smoke.toml")
    assert len(c.expand()) == 20
    assert c.duration_s == 2.0


def test_the_shipped_paper_uncertainty_campaign_spans_the_papers_box():
    c = load_campaign(ROOT / "hil" / "campaigns" / "paper-uncertainty.toml")
    runs = c.expand()
    assert len(runs) >= 1000 and c.link == "sil"
    assert {r.controller for r in runs} == {"robust", "nonrobust"}
    assert {Path(r.scenario).stem for r in runs} == {"rose-feasible", "circle"}
    box = {
        "load_mass_kg": (6.0, 40.0),
        "load_offset_m": (0.0, 0.35),
        "load_angle_rad": (0.0, 2 * math.pi),
        "armature_resistance_ohm": (0.5, 0.9),
        "coulomb_friction_n": (0.0, 0.4),
    }
    assert set(c.vary) == set(box)
    for key, (lo, hi) in box.items():
        values = [v for r in runs for v in np.atleast_1d(r.overrides[key])]
        assert lo <= min(values) and max(values) <= hi
        # the draws fill the range: the extreme tenths are both reached
        assert min(values) < lo + (hi - lo) / 10 and max(values) > hi - (hi - lo) / 10


def test_keep_logs_on_the_command_line_overrides_the_campaign_file(monkeypatch):
    """`campaign run --keep-logs` and `--no-keep-logs` set what the runs are sent with; without
    either, the file's keep_logs stands."""
    from omnitrack import cli
    from omnitrack.commands import campaign as command

    class Sent(Exception):
        pass

    def run(c, *args, **kwargs):
        raise Sent(c.keep_logs)

    monkeypatch.setattr(command.engine, "run", run)
    base = ["campaign", "run", "hil/campaigns/smoke.toml", "--out", "/nonexistent/out"]
    for extra, want in (([], False), (["--keep-logs"], True), (["--no-keep-logs"], False)):
        args = cli.build_parser().parse_args(base + extra)
        assert args.keep_logs is (None if not extra else want)
        with pytest.raises(Sent) as sent:
            args.func(args)
        assert sent.value.args == (want,), extra


def test_a_plan_is_part_of_its_scenario_s_runs_and_their_identity(tmp_path):
    """[campaign.plans] names a timing plan for a scenario: its runs carry it (and its CRC) in
    their identity, the command that reproduces one passes it, and a plan for another path, or
    for a scenario the campaign does not run, is refused."""
    from omnitrack import cli
    from omnitrack.campaign import engine

    plan = tmp_path / "plan"
    proc = subprocess.run(
        [sys.executable, "-m", "omnitrack", "path", "plan", "hil/scenarios/circle.toml",
         "--grid", "400", "--out", plan],
        capture_output=True, text=True, check=False, cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    plain = load_campaign(_write(tmp_path, GOOD)).expand()
    text = GOOD.replace(
        "duration_s = 1.0",
        f'duration_s = 1.0\nplans = {{ "hil/scenarios/circle.toml" = "{plan}" }}',
    )
    planned = load_campaign(_write(tmp_path, text)).expand()
    assert all(r.plan == str(plan / "plan.json") and r.plan_crc32 for r in planned)
    assert [r.overrides for r in planned] == [r.overrides for r in plain]
    assert not {r.run_id for r in planned} & {r.run_id for r in plain}
    row = {**_row("r", "robust", "ok", 0.01), "plan": planned[0].plan}
    args = cli.build_parser().parse_args(shlex.split(engine.reproduce_command(row))[1:])
    assert str(args.plan) == planned[0].plan
    other = text.replace(
        'plans = { "hil/scenarios/circle.toml"', 'plans = { "hil/scenarios/rose-feasible.toml"'
    )
    with pytest.raises(InputError, match="not one of campaign.scenarios"):
        load_campaign(_write(tmp_path, other))
    rose = text.replace(
        'scenarios = ["hil/scenarios/circle.toml"]',
        'scenarios = ["hil/scenarios/circle.toml", "hil/scenarios/rose-feasible.toml"]',
    )
    rose = rose.replace(
        'plans = { "hil/scenarios/circle.toml"', 'plans = { "hil/scenarios/rose-feasible.toml"'
    )
    with pytest.raises(InputError, match="planned for a circle path"):
        load_campaign(_write(tmp_path, rose))
