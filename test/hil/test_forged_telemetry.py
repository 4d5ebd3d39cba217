"""A stranger forges the firmware's telemetry during a run, with no session: over CAN every
TEL_* frame identifier from the controller's node, over LCM every TELEMETRY. The score is the
clean run's, bit for bit (it is the host build's replay of the run's inputs, logs/replay.py);
the frames fail their CRC under the run's session and are counted as foreign, and the run's line
names them (docs/security.md)."""

import time

import can
import lcm
from bus_attack import own_plant, run_under_attack

from hil_support import ROOT
from omnitrack.hil import bench
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import verdict
from omnitrack.messages import can_frames, lcmtypes

SCENARIO = ROOT / "hil" / "scenarios" / "circle.toml"
NODE = 1  # the controller's node, the bench's default
TELEMETRY = ("TEL_STEP", "TEL_DESIRED", "TEL_ESTIMATE", "TEL_U", "TEL_CLOCK")


def _request(out, link):
    return bench.Request(
        scenario=load_scenario(SCENARIO),
        controller="robust",
        plant="changed",
        out_dir=out,
        duration_s=2.0,
        seed=1,
        transport=link,
        plot=False,
        pace=1,  # at real time, so that the forgery overlaps the stepping
    )


def _score(result) -> dict:
    assert result.metrics is not None, result.message
    return {k: v for k, v in result.metrics.items() if k != "link"}


def _can_port() -> int:
    """The TCP port of this process's CAN run's SLCAN bus, from the plant's command line."""
    argv = own_plant()
    return int(argv[argv.index(b"--can") + 1].rsplit(b":", 1)[1])


def _forged_frames():
    """Every telemetry frame of the controller's node, with values that would wreck a score
    (X_d and the estimate at 7.6 m, u at 16, a path clock 4000 s behind), sealed under no
    session: what a stranger on the bus can send."""
    enc = can_frames.Encoder(node=NODE, session=0)
    values = {
        "TEL_STEP": {"u_h0": 2047, "u_h1": 2047, "u_h2": 2047, "status": 0, "counter": 0},
        "TEL_DESIRED": {"x": 124518, "y": 124518, "th": 0, "counter": 0},
        "TEL_ESTIMATE": {"x": 124518, "y": 124518, "th": 0, "counter": 0},
        "TEL_U": {"u0": 32767, "u1": 32767, "u2": 32767, "counter": 0},
        "TEL_CLOCK": {"lag": 4_000_000_000, "counter": 0},
    }
    return [enc.frame(name, **values[name]) for name in TELEMETRY]


def test_forged_can_telemetry_reaches_no_score_and_is_counted(tmp_path):
    clean = bench.run(_request(tmp_path / "clean", "can"))
    sent = []

    def attack(url, prefix, done):
        bus = can.Bus(
            interface="slcan",
            channel=f"socket://127.0.0.1:{_can_port()}",
            bitrate=1_000_000,
            sleep_after_open=0,
        )
        try:
            while not done.is_set():
                for frame_id, data in _forged_frames():
                    try:
                        bus.send(
                            can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)
                        )
                    except can.CanError:
                        return  # the run is over: the firmware closed its bus
                    sent.append(frame_id)
                time.sleep(0.002)
        finally:
            try:
                bus.shutdown()  # it writes a close command, to a bus that may be gone
            except can.CanError:
                pass

    forged = run_under_attack(_request(tmp_path / "forged", "can"), attack)
    assert {f & can_frames.CMD_MASK for f in sent} == {
        can_frames.database().get_message_by_name(n).frame_id for n in TELEMETRY
    }
    assert _score(forged) == _score(clean)
    assert forged.ok and clean.ok, (forged.message, clean.message)
    foreign = forged.metrics["link"]["plant_saw"]["foreign"]
    assert foreign > 0 and clean.metrics["link"]["plant_saw"]["foreign"] == 0
    assert verdict.strangers(forged.metrics).startswith(
        f"refused on the run's channels: {foreign} of another session"
    )


def test_forged_lcm_telemetry_reaches_no_score_and_is_counted(tmp_path):
    clean = bench.run(_request(tmp_path / "clean", "lcm"))

    def attack(url, prefix, done):
        types = lcmtypes.load()
        lc = lcm.LCM(url)
        seq = 0
        while not done.is_set():
            t = types.telemetry_t()
            t.seq, t.session = seq, 12345
            t.x_d = t.x_est = [7.6, 7.6, 0.0]
            t.u = t.duty = [16.0] * 3
            t.time_lag = 4000.0
            lc.publish(prefix + "TELEMETRY", t.encode())
            seq += 1
            time.sleep(0.001)

    forged = run_under_attack(_request(tmp_path / "forged", "lcm"), attack)
    assert _score(forged) == _score(clean)
    assert forged.ok, forged.message
    link = forged.metrics["link"]
    assert link["foreign_messages"] > 0 and clean.metrics["link"]["foreign_messages"] == 0
    assert "of another session" in verdict.strangers(forged.metrics)
