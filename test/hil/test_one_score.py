"""One score for one run: metrics.json outside its link section is bit-identical over SIL, LCM
and CAN, since X_d, u and the path clock come from the host build's replay of the run's recorded
inputs (host/omnitrack/logs/replay.py), not from the link's telemetry; every run is a
back-to-back test of the target against that replay; and a firmware whose law differs from the
design the bench was given fails it at the first step that differs."""

import hashlib
import json
import shutil
import subprocess

import pytest

from hil_support import ROOT, SCENARIOS, hil_cli
from omnitrack import builddir
from omnitrack.errors import InputError
from omnitrack.hil import bench, variants
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario

# The scenarios and durations of the acceptance (None: the scenario's own).
RUNS = {
    "circle": 10.0,
    "circle-timescaled": 10.0,
    "doorway": None,
    "rose-feasible-onpath": 60.0,
    "faults-cut": None,
}
LINKS = ("sil", "lcm", "can")
PAPER_HEADER = ROOT / "gains" / "paper_robot_gains.h"


def _run(out, scenario, link, duration_s, **kw):
    sc = load_scenario(SCENARIOS / f"{scenario}.toml")
    return bench.run(
        Request(
            scenario=sc,
            controller="robust",
            plant=sc.default_plant,
            out_dir=out,
            duration_s=duration_s,
            seed=1,
            transport=link,
            plot=False,
            **kw,
        )
    )


@pytest.fixture(scope="module", params=list(RUNS))
def runs(request, tmp_path_factory):
    base = tmp_path_factory.mktemp(request.param)
    return request.param, {
        link: _run(base / link, request.param, link, RUNS[request.param]) for link in LINKS
    }


def test_the_score_is_bit_identical_over_every_link(runs):
    name, by_link = runs
    scores = {}
    for link, result in by_link.items():
        assert result.metrics is not None, (link, result.message)
        # through JSON, as metrics.json has it: floats compared as written, bit for bit
        m = json.loads((result.out_dir / "metrics.json").read_text())
        assert m.pop("link")["name"] == link
        scores[link] = m
    assert scores["lcm"] == scores["sil"], name
    assert scores["can"] == scores["sil"], name
    check = scores["sil"]["back_to_back"]
    assert check["differ"] == 0 and check["target_only"] == 0, check
    assert check["steps"] == scores["sil"]["steps"] > 0
    assert scores["sil"]["theorem1"]["lhs"] is not None or name.startswith("faults")
    # faults-cut's trip is its stated outcome: the run passes, on each link alike
    assert all(r.ok for r in by_link.values()), {k: r.message for k, r in by_link.items()}


# The bit of K_P's first gain (Q4.27) flipped. Its last bit changes K_P e by under a thousandth
# of an LSB of Q11.20, a change no bridge command shows (it counts 1/4096 of the supply): the
# bridges of such a firmware are the design's, bit for bit, over a 20 s circle. Bit 16 changes
# the gain by 0.04 %, which they show within the first second.
FLIPPED_BIT = 16


def _firmware_with(tmp_path, header: str):
    """The posix LCM firmware built, as a design's build is (hil/variants.py), with `header`
    as its gains header."""
    vdir = tmp_path / "edited"
    (vdir / "gains").mkdir(parents=True)
    (vdir / "gains" / variants.HEADER).write_text(header)
    exe = vdir / "firmware" / "posix" / "omnitrack-fw"
    proc = subprocess.run(
        variants._make_argv(ROOT, vdir, [exe]), capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return exe


def _flipped_firmware(tmp_path, bit=FLIPPED_BIT):
    """The paper robot's gains header but for one bit of K_P's first gain: it still names the
    paper robot's file, so the bench takes it for that design."""
    text = PAPER_HEADER.read_text()
    head, sep, rest = text.partition("static const int32_t OT_KP[3] = {")
    first, comma, tail = rest.partition(",")
    flipped = str(int(first.strip()) ^ (1 << bit))
    return _firmware_with(tmp_path, head + sep + "\n    " + flipped + comma + tail)


def test_a_firmware_with_a_gain_s_lsb_flipped_fails_the_back_to_back_check(tmp_path):
    """One bit of one gain changed makes another law: the bench, told the firmware is the paper
    robot's design, catches it at the first step whose bridges differ, and says where."""
    result = _run(tmp_path / "run", "circle", "lcm", 1.0, firmware=_flipped_firmware(tmp_path))
    assert result.metrics is not None, result.message
    check = result.metrics["back_to_back"]
    assert check["differ"] > 0 and check["first_difference"].startswith("step "), check
    assert not result.ok and not result.metrics["ok"]
    assert result.message.startswith("back-to-back: the target's bridges differ from the host")
    first = check["first_difference"].split(":")[0]
    assert f"first at {first}: the target sent pwm_compare [" in result.message


@pytest.mark.parametrize("period", [8192, 2048, 1])
def test_a_firmware_whose_board_description_lies_is_refused_before_the_run(tmp_path, period):
    """The posix firmware with a board.json beside it that doubles, halves or sets its PWM
    period to 1: the plant would apply other voltages than the firmware means. The firmware's
    own facts (OT_BOARD_FACTS, in its file) say 4096: refused with exit 2, nothing run."""
    exe = tmp_path / "fw" / "omnitrack-fw"
    exe.parent.mkdir()
    shutil.copy2(builddir.path("firmware", "posix", "omnitrack-fw"), exe)
    (exe.parent / "board.json").write_text(f'{{"board": "posix", "pwm_period_counts": {period}}}')
    proc = hil_cli("run", SCENARIOS / "circle.toml", "--out", tmp_path / "o", "--firmware", exe)
    assert proc.returncode == 2 and proc.stdout == "", proc.stdout + proc.stderr
    assert proc.stderr == (
        f"error: {exe}: built for board posix at PWM period 4096, where its board description "
        f"says posix at {period}: refused\n"
    )
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_a_firmware_of_other_gains_than_the_design_given_is_refused_before_the_run(tmp_path):
    """A firmware whose header names another robot file than the design the bench is given."""
    strong = ROOT / "gains" / "paper_robot_strong.toml"
    other = hashlib.sha256(strong.read_bytes()).hexdigest()
    paper = ROOT / "gains" / "paper_robot.toml"
    ours = hashlib.sha256(paper.read_bytes()).hexdigest()
    exe = _firmware_with(tmp_path, PAPER_HEADER.read_text().replace(ours, other))
    sc = load_scenario(SCENARIOS / "circle.toml")
    req = Request(
        scenario=sc,
        controller="robust",
        plant="changed",
        out_dir=tmp_path / "o",
        duration_s=1.0,
        transport="lcm",
        firmware=exe,
        design={"robot_file": "gains/paper_robot.toml", "sha256": ours},
        plot=False,
    )
    with pytest.raises(
        InputError, match=f"not built with the gains of gains/paper_robot.toml .*{other}"
    ):
        bench.run(req)
    assert not (tmp_path / "o" / "metrics.json").exists()


def _lying_copy(tmp_path, variant: str, old: bytes, new: bytes):
    """The variant's posix firmware with one of the facts in its file rewritten (same length),
    so that the file agrees with what the bench is given and only the firmware's own report,
    from the code it runs, can tell."""
    exe = tmp_path / variant / "omnitrack-fw"
    exe.parent.mkdir()
    data = builddir.path("firmware", variant, "omnitrack-fw").read_bytes()
    assert data.count(old) == 1 and len(old) == len(new)
    exe.write_bytes(data.replace(old, new))
    exe.chmod(0o755)
    return exe


@pytest.mark.parametrize("link,variant", [("lcm", "posix"), ("can", "posix-can")])
def test_a_firmware_is_refused_on_the_pwm_period_it_reports_when_configured(
    tmp_path, link, variant
):
    """Its file says PWM period 8400, as its board.json does, but the code it runs counts 4096:
    what it reports over the link, answering the configuration, refuses the run with exit 2
    before step 0's sample."""
    exe = _lying_copy(tmp_path, variant, b"pwm_period_counts=4096\0", b"pwm_period_counts=8400\0")
    (exe.parent / "board.json").write_text('{"board": "posix", "pwm_period_counts": 8400}')
    out = tmp_path / "o"
    proc = hil_cli(
        "run", SCENARIOS / "circle.toml", "--link", link, "--duration", "1", "--out", out,
        "--firmware", exe,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.splitlines()[-1] == (
        f"error: {exe}: the firmware says it was built for PWM period 4096, not 8400: "
        "refused before its first sample"
    )
    assert not (out / "metrics.json").exists()
    steps = subprocess.run(
        [ROOT / ".venv" / "bin" / "omnitrack", "log", "info", out / "run.lcmlog"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert "PLANT" in steps.stdout and "SENSORS" not in steps.stdout, steps.stdout


@pytest.mark.parametrize("link,variant", [("lcm", "posix"), ("can", "posix-can")])
def test_a_firmware_is_refused_on_the_gains_it_reports_when_configured(tmp_path, link, variant):
    """Its file names the strong robot's gains, as the design given does, but it was built with
    the paper robot's: refused with exit 2 on what it reports (over CAN, the hash's first 8
    digits)."""
    strong = ROOT / "gains" / "paper_robot_strong.toml"
    other = hashlib.sha256(strong.read_bytes()).hexdigest()
    ours = hashlib.sha256((ROOT / "gains" / "paper_robot.toml").read_bytes()).hexdigest()
    exe = _lying_copy(
        tmp_path,
        variant,
        b"robot_sha256=" + ours.encode() + b"\0",
        b"robot_sha256=" + other.encode() + b"\0",
    )
    shutil.copy2(builddir.path("firmware", variant, "board.json"), exe.parent / "board.json")
    req = Request(
        scenario=load_scenario(SCENARIOS / "circle.toml"),
        controller="robust",
        plant="changed",
        out_dir=tmp_path / "o",
        duration_s=1.0,
        transport=link,
        firmware=exe,
        design={"robot_file": "gains/paper_robot_strong.toml", "sha256": other},
        plot=False,
    )
    said = ours if link == "lcm" else ours[:8]
    with pytest.raises(InputError, match=f"the gains of robot file {said}, not {other}: refused"):
        bench.run(req)
    assert not (tmp_path / "o" / "metrics.json").exists()


@pytest.mark.parametrize(
    "args, why",
    [
        (["--replay", "LOG", "--prefix", "OT_"], "--replay needs --sil, --prefix, --records"),
        (["--records", "DIR"], "--records is the output of --replay"),
        (["--replay", "LOG", "--prefix", "OT_", "--records", "DIR", "--log", "X"], "(not --log)"),
    ],
)
def test_the_plants_replay_refuses_what_it_cannot_do_in_one_line(tmp_path, args, why):
    log = tmp_path / "run.lcmlog"
    log.write_bytes(b"")
    argv = [str(a).replace("LOG", str(log)).replace("DIR", str(tmp_path)) for a in args]
    done = subprocess.run(
        [bench.plant_executable(), "--sil", *argv],
        capture_output=True,
        text=True,
        env={"OMNITRACK_SESSION": "1"},
    )
    assert done.returncode == 2
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and why in lines[0]


def test_a_replay_into_a_folder_that_is_not_there_fails_in_one_line(tmp_path):
    log = tmp_path / "run.lcmlog"
    log.write_bytes(b"")
    done = subprocess.run(
        [bench.plant_executable(), "--sil", "--replay", log, "--prefix", "OT_",
         "--records", tmp_path / "absent"],
        capture_output=True,
        text=True,
        env={"OMNITRACK_SESSION": "1"},
    )  # fmt: skip
    assert done.returncode == 8
    assert done.stderr.splitlines() == [
        f"error: cannot write the replay's records in {tmp_path / 'absent'}"
    ]


@pytest.mark.parametrize(
    "telemetry, why",
    [
        (b"\0" * 100, "the replay's telemetry holds no whole messages"),
        (None, "the replay's telemetry holds no whole messages"),
        ("other", "the replay's telemetry holds other messages"),
    ],
)
def test_replay_records_that_are_not_whole_messages_of_their_type_are_refused(
    tmp_path, telemetry, why
):
    """The scorer reads the replay's files as arrays only where they hold whole messages of
    their type: a cut file, a missing one, or messages of another type are refused in one line."""
    from omnitrack.logs import replay
    from omnitrack.logs.replay_process import Replay
    from omnitrack.messages import lcmtypes

    t = lcmtypes.load()
    size = lcmtypes.record_dtype(t.telemetry_t).itemsize
    if telemetry == "other":  # actuators' bytes, as many as a whole telemetry_t
        telemetry = (t.actuators_t().encode() * size)[:size]
    # a stand-in for the plant: its records folder is its sixth argument (replay_process.py)
    script = tmp_path / "fake-replay.sh"
    body = ""
    if telemetry is not None:
        source = tmp_path / "telemetry"
        source.write_bytes(telemetry)
        body = f"cp '{source}' \"$6/telemetry\"\n"
    script.write_text(
        '#!/bin/sh\n: > "$6/actuators"\n' + body + "echo 'replayed OT_ 0000000000000001' >&2\n"
    )
    script.chmod(0o755)
    log = tmp_path / "run.lcmlog"
    log.write_bytes(b"")
    with pytest.raises(InputError, match=why):
        replay.result(Replay([script], log, "OT_", 1))
