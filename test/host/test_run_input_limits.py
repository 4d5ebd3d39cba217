"""The run-input readers refuse what a run could not use, each in one line naming the file and
the key (exit 2): unknown tables and keys, wrong types, values beyond their physical range or a
stated bound, and files that are no files. No traceback, no hang, no value silently ignored."""

import math
import subprocess
import sys

import pytest

from host_support import PAPER_ROBOT, ROOT
from omnitrack import cli
from omnitrack.campaign.spec import load_campaign
from omnitrack.design import feasibility, ranges
from omnitrack.design.robot import load_robot, parse_robot
from omnitrack.errors import InputError
from omnitrack.hil import plant_sets
from omnitrack.hil.scenario import DURATION_MAX_S, load_scenario
from omnitrack.messages import busload

FAULTS_CUT = ROOT / "hil" / "scenarios" / "faults-cut.toml"
CIRCLE = ROOT / "hil" / "scenarios" / "circle.toml"
DOORWAY = ROOT / "hil" / "scenarios" / "doorway.toml"


@pytest.fixture(autouse=True)
def _at_root(monkeypatch):
    monkeypatch.chdir(ROOT)


def _refused(call, *expect):
    with pytest.raises(InputError) as info:
        call()
    text = str(info.value)
    assert "\n" not in text
    for part in expect:
        assert part in text, text
    return text


def _edited(tmp_path, source, old, new, name="s.toml"):
    text = source.read_text()
    assert old in text, old
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


# --- scenarios ------------------------------------------------------------------------------

ROBOT_LINE = 'robot = "gains/paper_robot.toml"'
SCENARIO_CASES = [
    # (source, old, new, the key the message names, its cause)
    (CIRCLE, "[actuator]", "[plant]\nmass_kg = 3\n[actuator]", "plant", "unknown table"),
    (CIRCLE, "[scenario]", "faults = 5\n[scenario]", "faults", "array of tables"),
    (CIRCLE, "u_limit = 1.0", "u_limit = 1.0\nfaults = 5", "actuator.faults", "unknown key"),
    (CIRCLE, "u_limit = 1.0", "u_limit = 1.0\nu_max = 2", "actuator.u_max", "unknown key"),
    (CIRCLE, "[path]", '[path]\nshape = "o"', "path.shape", "unknown key"),
    (CIRCLE, "seed = 1", "seed = 1\nowner = 3", "scenario.owner", "unknown key"),
    (CIRCLE, "duration_s = 60.0", "duration_s = 1e300", "path.duration_s", "at most 86400"),
    (CIRCLE, "duration_s = 60.0", "duration_s = inf", "path.duration_s", "finite"),
    (CIRCLE, "start_pose = [0.0,", "start_pose = [1e300,", "path.start_pose[0]", "must lie in"),
    (CIRCLE, "u_limit = 1.0", "u_limit = 1e-9", "actuator.u_limit", "must lie in"),
    (CIRCLE, ROBOT_LINE, 'robot = "/dev/zero"', "scenario.robot: /dev/zero", "a device"),
    (CIRCLE, ROBOT_LINE, 'robot = "a\\u0000b"', "scenario.robot", "NUL"),
    (CIRCLE, 'name = "circle"', 'name = "a\\nb"', "scenario.name", "printable"),
    (CIRCLE, ROBOT_LINE, "robot = 5", "scenario.robot", "must be a string"),
    (DOORWAY, "load_mass_kg = 10.0", "load_mass_kg = -1.0", "plants.loaded.load_mass_kg", ">= 0"),
    (DOORWAY, "load_mass_kg = 10.0", "substeps = 0", "plants.loaded.substeps", "> 0"),
    (DOORWAY, "load_mass_kg = 10.0", "substeps = 2.5", "plants.loaded.substeps", "whole number"),
    (
        DOORWAY,
        "load_mass_kg = 10.0",
        "include_wheel_inertia = 0.5",
        "plants.loaded.include_wheel_inertia",
        "whole number",
    ),
    (
        DOORWAY,
        "coulomb_friction_n = [0.2, 0.2, 0.3]",
        "coulomb_friction_n = [0.2, -0.2, 0.3]",
        "plants.loaded.coulomb_friction_n[1]",
        ">= 0",
    ),
    (DOORWAY, "width_m = 1.0", "width_m = 1e300", "door.width_m", "must lie in"),
    (DOORWAY, "width_m = 1.0", "width_m = 1.0\nlength_m = 2", "door.length_m", "unknown key"),
    (DOORWAY, "clearance_m = 0.133", "clearance_m = {a = 1}", "paper.clearance_m", "a note"),
    (
        DOORWAY,
        "clearance_m = 0.133",
        "clearance_m = 0.133\n[sensing]\nencoder_noise_counts = -2",
        "sensing.encoder_noise_counts",
        ">= 0",
    ),
    (
        DOORWAY,
        "[80.0, 2.0, 3.0,",
        "[80.0, 2.0, 1e300,",
        "path.waypoints[6]",
        "must lie in",
    ),
    (
        DOORWAY,
        "[15.0, 0.6, 0.0, 0.0,",
        "[0.01, 0.6, 0.0, 0.0,",
        "path.waypoints",
        "segments must last",
    ),
    (FAULTS_CUT, "duration_s = 0.2", "duration_s = 0.0", "faults[0].duration_s", "control period"),
    (FAULTS_CUT, "start_s = 1.0", "start_s = 5.0", "faults[0].start_s", "run ends at 3 s"),
    (FAULTS_CUT, 'kind = "cut"', 'kind = "cut"\nvolts = 3', "faults[0].volts", "not a parameter"),
    (FAULTS_CUT, "link_timeout_ms = 20", "link_timeout = 20", "failsafe.link_timeout", "unknown"),
]


@pytest.mark.parametrize(
    "source, old, new, key, cause", SCENARIO_CASES, ids=[c[3] for c in SCENARIO_CASES]
)
def test_a_bad_scenario_is_refused_naming_the_file_and_the_key(
    tmp_path, source, old, new, key, cause
):
    path = _edited(tmp_path, source, old, new)
    _refused(lambda: load_scenario(path), f"{path}: ", key, cause)


def test_a_device_a_fifo_or_a_folder_is_no_scenario_campaign_or_robot(tmp_path):
    import os

    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for path in ("/dev/zero", fifo, tmp_path):
        _refused(lambda p=path: load_scenario(p), str(path))
        _refused(lambda p=path: load_campaign(p), str(path))
        _refused(lambda p=path: load_robot(p), str(path))
        _refused(lambda p=path: plant_sets.shared_plants(p), str(path))


def test_a_plant_set_file_is_checked_as_a_scenarios_plant_sets(tmp_path):
    bad = tmp_path / "plants.toml"
    bad.write_text("[heavy]\nload_mass_kg = 1e300\n")
    _refused(lambda: load_scenario(CIRCLE, bad), str(bad), "heavy.load_mass_kg", "must lie in")
    bad.write_text("heavy = 5\n")
    _refused(lambda: load_scenario(CIRCLE, bad), str(bad), "heavy", "must be a table")


def test_a_fault_beyond_a_shorter_run_is_refused_before_the_run(tmp_path):
    from omnitrack.hil import bench
    from omnitrack.hil.request import Request

    sc = load_scenario(FAULTS_CUT)
    req = Request(sc, "robust", sc.default_plant, tmp_path / "out", duration_s=0.5)
    _refused(lambda: bench.run(req), str(FAULTS_CUT), "faults[0].start_s", "ends at 0.5 s")
    assert not (tmp_path / "out").exists()


def test_a_fault_the_log_does_not_record_is_reported_without_a_bound():
    from omnitrack.commands.summary import fault_outcome

    row = {"kind": "cut", "start_s": 1.0, "expect": "failsafe", "injected": False}
    row.update(passed=False, note="the log records no such fault")
    assert fault_outcome(row) == "failsafe expected: the log records no such fault"


# --- plant overrides and the flags of hil run -----------------------------------------------


@pytest.mark.parametrize(
    "args, cause",
    [
        (["--set", "substeps=2.5"], "substeps: must be a whole number"),
        (["--set", "load_mass_kg=-1"], "load_mass_kg: must be >= 0"),
        (["--set", "mass_kg=nan"], "mass_kg: must be a finite number"),
        (["--set", "supply_voltage_v=1e12"], "supply_voltage_v: must lie in"),
        (["--set", "encoder_noise_counts=-0.5"], "encoder_noise_counts: must be >= 0"),
        (["--set", "coulomb_friction_n=1,2"], "coulomb_friction_n: must be a list of 3"),
        (["--set", "x0=1,2,3"], "x0: unknown plant parameter"),
        (["--start-pose", "1e300,0,0"], "X,Y,THETA[0]: must lie in"),
        (["--start-pose", "0,0,inf"], "X,Y,THETA[2]: must be a finite number"),
        (["--duration", "1e300"], "--duration: must be at most 86400 s"),
        (["--timeout", "1e300"], "--timeout: must be at most"),
        (["--step-timeout", "1e300"], "--step-timeout: must be at most"),
        (["--seed", "9" * 5000], "--seed"),
        (["--pace", "1e3"], "--pace"),
    ],
)
def test_a_bad_flag_of_hil_run_is_refused_naming_it(tmp_path, capsys, args, cause):
    argv = ["hil", "run", str(CIRCLE), "--out", str(tmp_path / "out"), *args]
    assert _main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and cause in err.strip().splitlines()[-1], err
    assert not (tmp_path / "out").exists()


def _main(argv):
    """The command's exit status, whether argparse exits or cli.main returns it."""
    try:
        return cli.main(argv)
    except SystemExit as exc:
        return exc.code


def test_overrides_are_checked_by_the_bench_too(tmp_path):
    from omnitrack.hil import bench
    from omnitrack.hil.request import Request

    sc = load_scenario(CIRCLE)
    for overrides, cause in (
        ({"substeps": 0}, "substeps: must be > 0"),
        ({"divergence_radius_m": 1e300}, "divergence_radius_m: must lie in"),
        ({"mass_kg": True}, "mass_kg: must be a number"),
    ):
        req = Request(sc, "robust", "changed", tmp_path / "o", plant_overrides=overrides)
        _refused(lambda r=req: bench.run(r), cause)
    big = Request(sc, "robust", "changed", tmp_path / "o", duration_s=DURATION_MAX_S * 2)
    _refused(lambda: bench.run(big), "duration_s", "more than a run counts")


# --- robot files ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "old, new, key, cause",
    [
        ("supply_voltage_v = 12.0", "supply_voltage_v = 1e12", "motor.supply_voltage_v", "lie in"),
        ("mass_kg = 40.0", "mass_kg = 1e-300", "robot.mass_kg", "must lie in"),
        ("inertia_kgm2 = 0.68", "inertia_kgm2 = 1e300", "robot.inertia_kgm2", "must lie in"),
        ("angle_rad = 1.5707963267948966", "angle_rad = 1e300", "load.angle_rad", "must lie in"),
        ("1.3066, 1.3066, 4.11", "1.3066, 1e300, 4.11", "controller.kp_per_s2", "must lie in"),
        ("1.24, 1.24, 0.84]", "1e-300, 1.24, 0.84]", "controller.r_weight", "least eigenvalue"),
        ("[1.57, 1.57, 1.23", "[1e300, 1.57, 1.23", "controller.q_weight", "must lie in"),
        ("counts_per_rev = 8192", "counts_per_rev = 2147483647", "encoder.counts_per_rev", "lie"),
        ("[timing]", "[timing]\nperiod = 1", "timing.period", "unknown key"),
        ("[timing]", "[timings]\n[timing]", "timings", "unknown table"),
    ],
)
def test_every_robot_value_has_a_physical_range(tmp_path, old, new, key, cause):
    path = _edited(tmp_path, PAPER_ROBOT, old, new, "robot.toml")
    _refused(lambda: load_robot(path), str(path), key, cause)


def test_a_robot_file_that_is_no_text_is_one_line():
    _refused(lambda: parse_robot(b"\xff\xfe[robot]", "r.toml"), "r.toml: not UTF-8")
    _refused(lambda: parse_robot(b"a = " + b"[" * 100_000, "r.toml"), "r.toml: not valid TOML")


def test_the_feasibility_search_ends_at_either_end_of_the_supply():
    # beyond what a robot file may hold (its range refuses 1e12 V): the search itself holds
    robot = load_robot(PAPER_ROBOT)
    assert feasibility.shortest_t0(robot.replace(supply_voltage_v=1e12), "rose") == 1.0
    weak = robot.replace(supply_voltage_v=ranges.PLANT["supply_voltage_v"].low)
    assert feasibility.shortest_t0(weak, "rose") is None
    strong = robot.replace(supply_voltage_v=ranges.PLANT["supply_voltage_v"].high)
    assert 1.0 <= feasibility.shortest_t0(strong, "rose") < 279.6


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "omnitrack", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_gains_build_refuses_a_supply_of_a_terravolt_in_one_line(tmp_path):
    path = _edited(tmp_path, PAPER_ROBOT, "supply_voltage_v = 12.0", "supply_voltage_v = 1e12")
    res = _cli("gains", "build", path, "-o", tmp_path / "g.h")
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "motor.supply_voltage_v: must lie in" in res.stderr


@pytest.mark.parametrize("content", [b"\xff\xfe\x00", b"#define A 1\n\x00\n"], ids=["utf8", "nul"])
def test_gains_check_refuses_a_binary_header(tmp_path, capsys, content):
    header = tmp_path / "h.h"
    header.write_bytes(content)
    assert cli.main(["gains", "check", str(PAPER_ROBOT), str(header)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {header}: "), err


@pytest.mark.parametrize("header", ["/dev/zero", "."])
def test_gains_check_refuses_a_device_or_a_folder(capsys, header):
    assert cli.main(["gains", "check", str(PAPER_ROBOT), header]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {header}: "), err


# --- campaigns ------------------------------------------------------------------------------

CAMPAIGN = """
[campaign]
name = "t"
seed = 7
runs = 2
scenarios = ["hil/scenarios/circle.toml"]
duration_s = 1.0

[vary.load_mass_kg]
dist = "uniform"
low = 0.0
high = 40.0

[start_pose.dx_m]
dist = "normal"
mean = 0.0
std = 0.01
"""


@pytest.mark.parametrize(
    "old, new, key, cause",
    [
        ("low = 0.0\nhigh = 40.0", "low = -1.7e308\nhigh = 1.7e308", "vary.load_mass_kg", "width"),
        ("[vary.load_mass_kg]", "[vary.load_angle_rad]", "vary.load_angle_rad.high", "lie in"),
        ("high = 40.0", "high = 1e300", "vary.load_mass_kg.high", "must lie in"),
        ("high = 40.0", "high = inf", "vary.load_mass_kg.high", "finite"),
        ("std = 0.01", "std = 1e308", "start_pose.dx_m.low", "mean - 10 std"),
        ("std = 0.01", "std = nan", "start_pose.dx_m.std", "finite"),
        ("mean = 0.0", "mean = 999.99", "start_pose.dx_m.high", "mean + 10 std"),
        ("duration_s = 1.0", "duration_s = 1e300", "campaign.duration_s", "at most 86400"),
        ("duration_s = 1.0", "duration_s = 1.0\ntimeout_s = 1e300", "campaign.timeout_s", "most"),
        ("[start_pose.dx_m]", "[start_pose.dx_m]\nx = 1", "start_pose.dx_m.x", "not a field"),
    ],
)
def test_a_campaigns_distributions_are_bounded(tmp_path, old, new, key, cause):
    assert old in CAMPAIGN
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.replace(old, new, 1))
    _refused(lambda: load_campaign(path), str(path), key, cause)


def test_a_start_pose_offset_may_not_take_a_scenario_out_of_range(tmp_path):
    path = tmp_path / "c.toml"
    far = CAMPAIGN.replace("mean = 0.0", "mean = 996.0").replace("circle", "rose-feasible")
    path.write_text(far)
    # rose-feasible starts at x = 6 m: 6 + 996 m passes the 1000 m of the range
    _refused(lambda: load_campaign(path), str(path), "start_pose of draw 0", "must lie in")


def test_a_campaign_shorter_than_a_scenarios_fault_is_refused(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.replace("circle.toml", "faults-cut.toml"))
    _refused(lambda: load_campaign(path), str(path), "campaign.duration_s", "faults[0].start_s")


# --- can busload ----------------------------------------------------------------------------


def test_busload_refuses_rates_beyond_the_firmwares_and_never_prints_inf(capsys):
    _refused(lambda: busload.rows(loop_hz=1e308), "loop rate must lie in")
    _refused(lambda: busload.rows(loop_hz=math.nan), "loop rate")
    _refused(lambda: busload.total_fraction(bitrate=0), "bit rate")
    _refused(lambda: busload.rows(telemetry_every=10**400), "telemetry_every")
    assert _main(["can", "busload", "--loop-hz", "1e308"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "10000" in err.strip().splitlines()[-1], err
    assert _main(["can", "busload", "--loop-hz", "10000", "--telemetry-every", "1"]) == 0
    assert "inf" not in capsys.readouterr().out
