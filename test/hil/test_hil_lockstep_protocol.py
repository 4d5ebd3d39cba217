"""The plant's side of the lock-step protocol, driven by the test acting as the firmware:
what the bridges apply (PWM quantisation, supply limit) and what the encoders report."""

import math
import subprocess

import lcm
import numpy as np
import pytest

from hil_support import PLANT, ROOT
from omnitrack.design.robot import load_robot
from omnitrack.hil import lcm_transport
from omnitrack.hil.board import beside
from omnitrack.hil.target import posix_firmware
from omnitrack.messages import lcmtypes

# The posix board's PWM period and the paper robot's encoder, as the bench gives them.
PWM = beside(posix_firmware()).pwm_period_counts
CPR = load_robot(ROOT / "gains" / "paper_robot.toml").encoder_counts_per_rev


class FakeFirmware:
    """Answers SENSORS k with command(k) and keeps every plant state and sensor reading."""

    def __init__(self, url, prefix, command):
        self.t = lcmtypes.load()
        self.bus = lcm.LCM(url)
        self.prefix, self.command = prefix, command
        self.sensors, self.states = {}, {}
        self.bus.subscribe(prefix + "SENSORS", self.on_sensors)
        self.bus.subscribe(prefix + "PLANT", self.on_plant)

    def on_sensors(self, _, data):
        s = self.t.sensors_t.decode(data)
        self.sensors[s.seq] = s
        a = self.t.actuators_t()
        a.utime, a.seq, a.session = s.utime, s.seq, s.session
        a.duty_q20, a.pwm_compare, a.direction = self.command(s.seq)
        self.bus.publish(self.prefix + "ACTUATORS", a.encode())

    def on_plant(self, _, data):
        m = self.t.plant_state_t.decode(data)
        self.states[m.seq] = m


def _drive(command, steps, extra):
    """Runs the plant for `steps` against a FakeFirmware answering `command`, with the plant's
    options `extra`; returns (the fake firmware, prefix, return code, stdout, stderr)."""
    port = lcm_transport.free_udp_port()
    url, prefix = lcm_transport.lcm_url(port), f"PROTO{port}_"
    fw = FakeFirmware(url, prefix, command)
    fw.bus.handle_timeout(0)  # opens the receive socket before the plant publishes
    plant = subprocess.Popen(
        [
            str(PLANT),
            "--lcm-url",
            url,
            "--prefix",
            prefix,
            "--progress-every",
            "0",
            "--set",
            f"steps={steps}",
            "--set",
            f"pwm_period_counts={PWM}",
            "--set",
            f"encoder_counts_per_rev={CPR}",
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        while plant.poll() is None:
            fw.bus.handle_timeout(50)
        while fw.bus.handle_timeout(50) > 0:
            pass
    finally:
        if plant.poll() is None:
            plant.kill()
    out, err = plant.communicate()
    return fw, prefix, plant.returncode, out, err


def run_lockstep(command, steps=300, extra=()):
    # every step's state on the bus, where the fake firmware reads it
    fw, _, code, out, err = _drive(command, steps, ["--plant-every", "1", *extra])
    assert code == 0, err
    assert sorted(fw.states) == list(range(steps + 1))
    return fw, out


def test_bridges_apply_compare_over_period_within_the_supply():
    cmd = lambda k: ([999999, 0, -5], [1000, PWM, PWM + 904], [1, -1, -1])  # noqa: E731
    fw, _ = run_lockstep(cmd)
    for k in range(1, 300):
        # Voltage held during step k-1: compare / period, direction, clamped to the period;
        # duty_q20 is ignored within the supply limit.
        np.testing.assert_array_equal(fw.states[k].voltage, [12.0 * 1000 / PWM, -12.0, -12.0])


def test_lifted_limit_applies_the_duty_rounded_to_the_pwm_step():
    duty = [int(1.5 * 2**20) + 77, -int(3.2 * 2**20), int(250 * 2**20)]
    fw, _ = run_lockstep(
        lambda k: (duty, [PWM, PWM, PWM], [1, -1, 1]), extra=["--set", "u_limit=100"]
    )
    expect = [12.0 * round(d / 2**20 * PWM) / PWM for d in duty[:2]] + [12.0 * 100]
    np.testing.assert_allclose(fw.states[5].voltage, expect, rtol=0, atol=1e-12)


def test_encoders_count_floor_of_the_wheel_angle_and_wrap_like_int32():
    fw, _ = run_lockstep(lambda k: ([0] * 3, [2000, 700, 3000], [1, -1, 1]))
    moved = 0
    for k, s in fw.sensors.items():
        angle = fw.states[k].wheel_angle
        expect = [((math.floor(a * CPR / (2 * math.pi)) + 2**31) % 2**32) - 2**31 for a in angle]
        assert list(s.encoder) == expect
        moved = max(moved, max(abs(c) for c in s.encoder))
    assert moved > 50


def test_encoder_noise_has_the_set_deviation():
    fw, _ = run_lockstep(
        lambda k: ([0] * 3, [0] * 3, [0] * 3),
        steps=2000,
        extra=["--set", "encoder_noise_counts=3.0", "--set", "seed=5"],
    )
    # At rest the angle stays 0: the readings are floor(noise).
    readings = np.array([s.encoder for s in fw.sensors.values()], dtype=float) + 0.5
    assert readings.std() == pytest.approx(3.0, rel=0.08)
    assert abs(readings.mean()) < 0.3


def test_the_bus_carries_every_tenth_plant_state_and_the_log_every_one(tmp_path):
    """By default PLANT goes to the bus at seq 0, every 10th and the last; the log holds all."""
    log = tmp_path / "run.lcmlog"
    steps = 95
    fw, prefix, code, _, err = _drive(
        lambda seq: ([0] * 3, [0] * 3, [1] * 3), steps, ["--log", str(log)]
    )
    assert code == 0, err
    assert sorted(fw.states) == [0, *range(10, steps, 10), steps]
    logged = [e for e in lcm.EventLog(str(log), "r") if e.channel == prefix + "PLANT"]
    assert [lcmtypes.load().plant_state_t.decode(e.data).seq for e in logged] == list(
        range(steps + 1)
    )


def test_plant_every_refuses_what_is_not_a_whole_step_count():
    for bad in ("0", "-3", "2.5", "1e7", "x"):
        out = subprocess.run(
            [
                str(PLANT),
                "--lcm-url",
                "udpm://239.255.76.67:7667?ttl=0",
                "--prefix",
                "P_",
                "--plant-every",
                bad,
            ],
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert out.returncode == 2
        assert out.stderr.count("\n") == 1 and "--plant-every" in out.stderr
