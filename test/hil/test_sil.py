"""--link sil (the firmware inside the plant's process) against the LCM bench (the firmware as a
process of its own): for every scenario and the same seed, the commands of run.lcmlog's
ACTUATORS are the same byte for byte, and so are metrics.json's figures but the real-time factor."""

import sys
from pathlib import Path

import pytest

from hil_support import ROOT, SCENARIOS
from omnitrack.errors import InputError
from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario

sys.path.insert(0, str(ROOT / "scripts"))
import compare_runs  # noqa: E402

SEED = 11
DURATION_S = 10.0


def _run(tmp: Path, name: str, transport: str, duration_s: float = DURATION_S, **kw):
    return bench.run(_request(tmp, name, transport, duration_s, **kw))


def _request(tmp: Path, name: str, transport: str, duration_s: float = DURATION_S, **kw):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    return Request(
        scenario=scenario,
        controller="robust",
        plant=scenario.default_plant,
        out_dir=tmp / transport / name,
        # a fault scenario runs whole: a fault past a shortened run's end is refused
        duration_s=scenario.duration_s if scenario.faults else min(duration_s, scenario.duration_s),
        seed=SEED,
        transport=transport,
        plot=False,
        **kw,
    )


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIOS.glob("*.toml")))
def test_sil_commands_and_metrics_equal_the_lcm_bench(tmp_path, name):
    lcm_run = _run(tmp_path, name, "lcm")
    sil_run = _run(tmp_path, name, "sil")
    assert sil_run.ok == lcm_run.ok, (lcm_run.message, sil_run.message)
    a = compare_runs.actuators(lcm_run.out_dir / "run.lcmlog")
    b = compare_runs.actuators(sil_run.out_dir / "run.lcmlog")
    assert len(a) >= 1000
    first = next((k for k, (x, y) in enumerate(zip(a, b)) if x != y), None)
    assert first is None, f"the commands differ first at #{first}"
    assert len(a) == len(b)
    assert compare_runs.compare(lcm_run.out_dir, sil_run.out_dir) == []
    # No firmware process ran: the plant's stderr is the only one.
    assert not (sil_run.out_dir / "firmware.stderr.txt").exists()


def test_with_time_scaling_off_every_command_is_the_unscaled_run_s(tmp_path):
    """circle-timescaled with its option turned off (hil run --no-time-scaling) is circle.toml,
    the scenario without the option: the same commands byte for byte. With it on, they differ
    once the circle's feedforward passes the supply, and the path's clock falls behind."""
    plain = _run(tmp_path / "plain", "circle", "sil")
    off = _run(tmp_path / "off", "circle-timescaled", "sil", options={"time_scaling": False})
    on = _run(tmp_path / "on", "circle-timescaled", "sil")
    assert plain.ok and off.ok and on.ok, (plain.message, off.message, on.message)
    a, b, c = (compare_runs.actuators(r.out_dir / "run.lcmlog") for r in (plain, off, on))
    assert len(a) >= 10_000
    assert a == b
    assert a != c
    assert off.metrics["time_lag_s"] == 0.0 and plain.metrics["time_lag_s"] == 0.0
    assert on.metrics["time_lag_s"] > 0.1
    assert on.metrics["saturated_fraction"] < plain.metrics["saturated_fraction"]


def test_sil_refuses_another_target(tmp_path):
    with pytest.raises(InputError, match="inside the plant"):
        _run(tmp_path, "circle", "sil", target="standin")


def test_a_blind_forger_on_the_bus_of_a_sil_run_is_ignored_counted_and_reported(tmp_path):
    """The bench's messages still travel over LCM in SIL: a forger's ACTUATORS, TELEMETRY and RUN
    of another session, sent while the run steps, are counted as foreign, named on the run's line,
    and neither acted on nor scored."""
    import time

    import lcm
    from bus_attack import run_under_attack

    from omnitrack.logs import verdict
    from omnitrack.messages import lcmtypes, protocol
    from test_hil_forgery import plant_states, score

    def attack(url, prefix, done):
        types = lcmtypes.load()
        lc = lcm.LCM(url)
        run = types.run_control_t()
        run.command, run.scenario, run.session, run.u_limit = (
            protocol.CMD_RUN,
            "forged",
            12345,
            2047.0,
        )
        seq = 0
        while not done.is_set():
            seq += 1
            a = types.actuators_t()
            a.seq, a.session = seq, 12345
            a.duty_q20, a.pwm_compare, a.direction = [2**20] * 3, [4096] * 3, [1, 1, 1]
            lc.publish(prefix + "ACTUATORS", a.encode())
            if seq % 50 == 0:
                lc.publish(prefix + "RUN", run.encode())
            time.sleep(0.0005)

    # Paced at real time, so that the forgery overlaps the stepping.
    clean = _run(tmp_path / "clean", "rose-feasible", "sil", pace=1, duration_s=2.0)
    assert clean.ok, clean.message
    forged = run_under_attack(
        _request(tmp_path / "forged", "rose-feasible", "sil", pace=1, duration_s=2.0), attack
    )
    # named, and failing nothing: nothing the forger sent was acted on or scored
    assert forged.ok, forged.message
    assert "another session" in verdict.strangers(forged.metrics)
    assert forged.metrics["link"]["foreign_messages"] > 0
    assert plant_states(forged.out_dir) == plant_states(clean.out_dir)
    assert score(forged) == score(clean)
