"""Fault injection on the bench, one test per kind: each fault, alone on a straight waypoint run,
has the outcome it states (tracking recovers within its bound, or the failsafe trips within
its bound with the bridges in the safe state), no process crashes, and the log records the
fault. The fault schedule is seeded and reproduces bit for bit; faults the protocol absorbs
leave the plant's physics bit-identical to a run without them; and the link watchdog trips
after the same firmware time at 1x and at 100x real time."""

import lcm
import pytest

from hil_support import ROOT
from omnitrack.hil import bench
from omnitrack.hil.scenario import load_scenario
from omnitrack.messages import lcmtypes, protocol

BASE = """
[scenario]
name = "fault-{kind}"
source = "Section 6 waypoint path, a straight run, one fault"
robot = "{robot}"
default_plant = "primitive"   # the nominal plant: what changes is the fault's doing
seed = {seed}

[path]
kind = "waypoints"   # a straight run at 0.06 m/s, within the drive: the wheels turn
duration_s = {duration}
start_pose = [0.0, 0.0, 0.0]
waypoints = [
    [0.0,  0.0,   0.0,   0.0, 0.0,  0.0,  0.0],
    [1.0,  0.025, 0.015, 0.0, 0.05, 0.03, 0.0],
    [20.0, 0.975, 0.585, 0.0, 0.05, 0.03, 0.0],
    [21.0, 1.0,   0.6,   0.0, 0.0,  0.0,  0.0],
]

[actuator]
u_limit = 1.0

[paper]
note = "none"
{failsafe}
[[faults]]
kind = "{kind}"
start_s = 1.0
duration_s = {window}
{params}
"""

RECOVER = 'expect = "recover"\nrecover_within_s = {within}\nrecover_error_m = {error}'
FAILSAFE = 'expect = "failsafe"\ntrip_within_ms = {bound}'

# kind: (window s, parameters, expected outcome, run length s). The recovery bounds are about
# 1.5 times what was measured: the paper's design settles with its slowest pole, -1.23 1/s,
# so a disturbed run takes seconds to come back within 5 mm (docs/results/faults.md).
CASES = {
    "drop": (1.0, "p = 0.3", RECOVER.format(within=3.5, error=0.005), 6.0),
    "delay": (1.0, "ms = 5.0", RECOVER.format(within=1.0, error=0.005), 3.5),
    "duplicate": (0.5, "p = 1.0", RECOVER.format(within=0.0, error=0.005), 2.0),
    "reorder": (0.5, "p = 1.0", RECOVER.format(within=0.0, error=0.005), 2.0),
    "corrupt": (0.5, "p = 0.3", RECOVER.format(within=3.5, error=0.005), 5.5),
    "cut": (0.2, "", FAILSAFE.format(bound=22.0), 2.0),
    "encoder_stuck": (0.2, "wheel = 2", RECOVER.format(within=3.0, error=0.005), 4.5),
    "encoder_glitch": (0.001, "wheel = 1\ncounts = 20000", FAILSAFE.format(bound=2.0), 2.0),
    "encoder_noise": (0.5, "sigma = 2.0", RECOVER.format(within=1.0, error=0.005), 3.0),
    "slip": (1.0, "wheel = 0\ngrip = 0.2", RECOVER.format(within=1.0, error=0.005), 3.5),
    "stall": (2.0, "wheel = 2", FAILSAFE.format(bound=2000.0), 3.5),
    "supply_sag": (1.0, "volts = 9.0", RECOVER.format(within=3.5, error=0.005), 6.0),
    "load_step": (1.0, "kg = 20.0", RECOVER.format(within=1.0, error=0.005), 3.5),
    "firmware_kill": (0.2, "", FAILSAFE.format(bound=2.0), 2.0),
}


# A locked wheel is not pushed to the limit by the paper's gentle gains (the other wheels
# saturate, and they turn): the path is lost instead, and a tracking bound of 5 cm trips.
FAILSAFE_TABLES = {"stall": "[failsafe]\ntrack_error_m = 0.05\n"}


def scenario(
    tmp_path, kind, seed=1, failsafe=None, window=None, params=None, expect=None, duration=None
):
    w, p, e, d = CASES[kind]
    if failsafe is None:
        failsafe = FAILSAFE_TABLES.get(kind, "")
    text = BASE.format(
        kind=kind,
        robot=ROOT / "gains" / "paper_robot.toml",
        seed=seed,
        duration=duration or d,
        failsafe=failsafe,
        window=w if window is None else window,
        params="\n".join(
            x for x in ((p if params is None else params), (e if expect is None else expect)) if x
        ),
    )
    path = tmp_path / f"fault-{kind}-{seed}.toml"
    path.write_text(text)
    return load_scenario(path)


def clean_scenario(tmp_path, duration):
    text = BASE.format(
        kind="none",
        robot=ROOT / "gains" / "paper_robot.toml",
        seed=1,
        duration=duration,
        failsafe="",
        window=0,
        params="",
    )
    path = tmp_path / "clean.toml"
    path.write_text(text[: text.index("[[faults]]")])
    return load_scenario(path)


def run(tmp_path, sc, name, **kw):
    req = bench.Request(
        scenario=sc,
        controller="robust",
        plant="primitive",
        out_dir=tmp_path / name,
        plot=False,
        **kw,
    )
    return bench.run(req)


def channel_messages(out, suffix):
    return [
        e.data
        for e in lcm.EventLog(str(out / "run.lcmlog"), "r")
        if e.channel.endswith("_" + suffix)
    ]


@pytest.mark.parametrize("kind", sorted(CASES))
def test_each_fault_has_its_stated_outcome(tmp_path, kind):
    sc = scenario(tmp_path, kind)
    result = run(tmp_path, sc, kind)
    assert result.ok, result.message
    (row,) = result.metrics["faults"]
    assert row["injected"] and row["passed"], row
    # the log records the fault's begin and end
    types = lcmtypes.load()
    marks = [types.fault_t.decode(d) for d in channel_messages(result.out_dir, "FAULT")]
    assert [(m.kind, m.active) for m in marks][:2] == [(kind, 1), (kind, 0)]
    assert marks[0].utime == 1_000_000
    if row["expect"] == "failsafe":
        assert result.metrics["failsafe"]["tripped"] or kind == "firmware_kill"
    else:
        assert not result.metrics["failsafe"]["tripped"]


@pytest.mark.parametrize("kind", ["drop", "encoder_noise"])
def test_the_fault_schedule_is_seeded(tmp_path, kind):
    a = run(tmp_path, scenario(tmp_path, kind, seed=3), "a")
    b = run(tmp_path, scenario(tmp_path, kind, seed=3), "b")
    c = run(tmp_path, scenario(tmp_path, kind, seed=4), "c")
    pa, pb, pc = (channel_messages(r.out_dir, "PLANT") for r in (a, b, c))
    types = lcmtypes.load()

    def states(msgs):
        """The state of each step, by its seq: the plant's states before the run's start (it
        sends them until the bench hears one) are as many as that took, which timing decides."""
        out = {}
        for m in msgs:
            state = types.plant_state_t.decode(m)
            out.setdefault(state.seq, tuple(state.x))
        return out

    assert states(pa) == states(pb)  # the same seed: bit for bit
    assert states(pa) != states(pc)


@pytest.mark.parametrize("kind", ["duplicate", "reorder"])
def test_faults_the_protocol_absorbs_leave_the_physics_unchanged(tmp_path, kind):
    """A repeated sample is answered with the stored reply, an older one is ignored: the plant
    receives the same commands as without the fault, and its states are identical."""
    faulty = run(tmp_path, scenario(tmp_path, kind), "faulty")
    # the same path, start, plant and seed without any fault
    clean = run(tmp_path, clean_scenario(tmp_path, duration=2.0), "clean")
    assert faulty.ok and clean.ok, (faulty.message, clean.message)
    types = lcmtypes.load()

    def states(r, n):
        return [
            tuple(types.plant_state_t.decode(m).x) for m in channel_messages(r.out_dir, "PLANT")
        ][:n]

    n = 900
    assert states(faulty, n) == states(clean, n)
    stale = faulty.timing["plant_saw"]
    assert stale.get("free_run_steps", 0) == 0


@pytest.mark.parametrize("pace", [1, 100])
def test_the_watchdog_trips_after_the_same_firmware_time_at_any_pace(tmp_path, pace):
    sc = scenario(tmp_path, "cut", duration=1.5)
    result = run(tmp_path, sc, f"pace{pace}", pace=pace)
    assert result.ok, result.message
    (row,) = result.metrics["faults"]
    # the supervisor's command carries its own clock's reading: 20 ms after the last sample
    # and at most 2 periods more, whatever the pace
    assert 20.0 <= row["after_last_sample_ms"] <= 22.0, row
    types = lcmtypes.load()
    acts = [types.actuators_t.decode(m) for m in channel_messages(result.out_dir, "ACTUATORS")]
    # each clock tick of the cut is answered: with the held bridges, then the safe state
    ticks = [a for a in acts if a.seq == protocol.ACTUATORS_UNSOLICITED_SEQ]
    assert len(ticks) == 200
    tripped = [a for a in ticks if a.status & protocol.STATUS_FAILSAFE]
    assert ticks.index(tripped[0]) == 19  # the 20th tick: 20 ms after the last sample
    u = tripped[0]
    assert u.status & protocol.STATUS_FAILSAFE and u.status & protocol.STATUS_FAULT_LINK
    assert list(u.direction) == [0, 0, 0]
    assert list(u.pwm_compare) == [4096, 4096, 4096]  # the brake


@pytest.mark.parametrize("state, compare", [("coast", 0), ("brake", 4096)])
def test_the_safe_state_is_the_one_chosen(tmp_path, state, compare):
    sc = scenario(tmp_path, "encoder_glitch", failsafe=f'[failsafe]\nsafe_state = "{state}"\n')
    result = run(tmp_path, sc, state)
    assert result.ok, result.message
    types = lcmtypes.load()
    acts = [types.actuators_t.decode(m) for m in channel_messages(result.out_dir, "ACTUATORS")]
    after = [a for a in acts if a.utime >= 1_000_000]
    assert after and all(a.status & protocol.STATUS_FAILSAFE for a in after)
    assert all(
        list(a.pwm_compare) == [compare] * 3 and list(a.direction) == [0, 0, 0] for a in after
    )


def test_bad_fault_tables_are_refused_with_one_line(tmp_path):
    from omnitrack.errors import InputError

    for params, why in [
        ("p = 1.5", "p"),
        ("wheel = 3", "wheel"),
        ("gama = 1", "gama"),
    ]:
        with pytest.raises(InputError, match=why):
            scenario(tmp_path, "drop" if why != "wheel" else "slip", params=params)
    with pytest.raises(InputError, match="expect"):
        scenario(tmp_path, "drop", expect='expect = "maybe"')
