"""Forged traffic during a run, from a process that reads the run's channels off the process
list as any user can: blind forgeries (without the session) are ignored, counted, named on the
run's line and leave the physics and the score exactly as in a clean run; forgeries that copy the
session from the bus are caught as second senders, and fail the run (docs/security.md)."""

import re
import time

import lcm
from bus_attack import run_under_attack

from hil_support import ROOT
from omnitrack.hil import bench
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import verdict
from omnitrack.messages import lcmtypes, protocol

SCENARIO = ROOT / "hil" / "scenarios" / "rose-feasible.toml"


def run_with(tmp_path, name, attack, duration=2.0):
    sc = load_scenario(SCENARIO)
    req = bench.Request(
        scenario=sc,
        controller="robust",
        plant="changed",
        out_dir=tmp_path / name,
        duration_s=duration,
        plot=False,
        # at real time, so that the forgery overlaps the stepping however busy the machine:
        # unpaced, the run can end before the forger has found it
        pace=1,
    )
    return run_under_attack(req, attack)


def plant_states(out):
    types = lcmtypes.load()
    return [
        tuple(types.plant_state_t.decode(e.data).x)
        for e in lcm.EventLog(str(out / "run.lcmlog"), "r")
        if e.channel.endswith("_PLANT")
    ]


def score(result) -> dict:
    """metrics.json but its link section: what no link and no stranger changes."""
    return {k: v for k, v in result.metrics.items() if k != "link"}


def sniff_session(lc, prefix, done):
    types = lcmtypes.load()
    got = []
    sub = lc.subscribe(prefix + "SENSORS", lambda c, d: got.append(types.sensors_t.decode(d)))
    while not got and not done.is_set():
        lc.handle_timeout(20)
    lc.unsubscribe(sub)
    return got[-1] if got else None


def full_duty_stream(session_of):
    """Publishes full-duty ACTUATORS for the steps ahead and a RUN with the lifted limit."""

    def attack(url, prefix, done):
        types = lcmtypes.load()
        lc = lcm.LCM(url)
        s = sniff_session(lc, prefix, done)
        session = session_of(s)
        run = types.run_control_t()
        run.command, run.scenario, run.trajectory, run.robust = (
            protocol.CMD_RUN,
            "forged",
            protocol.TRAJ_CIRCLE,
            1,
        )
        run.u_limit, run.t0, run.x0, run.steps, run.session = (
            2047.0,
            150.0,
            [0.0, 0.0, 0.0],
            1000,
            session,
        )
        seq = s.seq if s else 0
        while not done.is_set():
            seq += 1
            a = types.actuators_t()
            a.seq, a.session = seq, session
            a.duty_q20, a.pwm_compare, a.direction = [2**20] * 3, [4096] * 3, [1, 1, 1]
            lc.publish(prefix + "ACTUATORS", a.encode())
            t = types.telemetry_t()
            t.seq, t.session = seq + 50, session
            lc.publish(prefix + "TELEMETRY", t.encode())
            if seq % 50 == 0:
                lc.publish(prefix + "RUN", run.encode())
            time.sleep(0.0005)

    return attack


def test_a_blind_forger_is_ignored_counted_and_reported(tmp_path):
    clean = bench.run(
        bench.Request(
            scenario=load_scenario(SCENARIO),
            controller="robust",
            plant="changed",
            out_dir=tmp_path / "clean",
            duration_s=2.0,
            plot=False,
        )
    )
    assert clean.ok, clean.message
    forged = run_with(tmp_path, "blind", full_duty_stream(lambda s: 12345))
    # named on the run's line, and failing nothing: none of it was acted on or scored
    assert forged.ok, forged.message
    assert "another session" in verdict.strangers(forged.metrics)
    link = forged.metrics["link"]
    assert link["foreign_messages"] > 0 or link["plant_saw"]["foreign"] > 0
    # nothing the forger sent was acted on: the physics is the clean run's, bit for bit
    assert plant_states(forged.out_dir) == plant_states(clean.out_dir)
    assert score(forged) == score(clean)


def test_a_forger_that_copies_the_session_is_caught_as_a_second_sender(tmp_path):
    forged = run_with(tmp_path, "sniffed", full_duty_stream(lambda s: s.session))
    assert not forged.ok
    # caught either way: as a second sender, or as a command ahead of its step (out of order)
    assert re.search(r"second sender|another session|out-of-order", forged.message), forged.message
    if forged.metrics is not None:
        link = forged.metrics["link"]
        caught = link["conflicting_messages"] + link["plant_saw"].get("conflicts", 0)
        assert caught > 0 or link["foreign_reported_steps"] > 0, forged.metrics
