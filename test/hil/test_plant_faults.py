"""The plant's fault injection, bridge model, session and second-sender checks.

Physics is checked without LCM (--open-loop, --derivative) against the motor and body equations;
the lock-step side against a responder in this file that answers like the firmware (a new
sample once, a repeat with the same reply, an older one not at all) and keeps what it saw.
"""

import json
import math
import os
import subprocess
import time

import lcm
import numpy as np
import pytest

from hil_support import PLANT
from omnitrack.hil import lcm_transport
from omnitrack.messages import lcmtypes, protocol

# Table 1-3 values, to derive the expectations independently of the plant.
M, LOAD, I, L = 40.0, 6.0, 0.68, 0.423
RA, KE, KT, N, FV, VS, R = 0.56, 0.021, 0.028, 1.0, 0.054, 12.0, 0.017
PWM = 4096
PERIOD = 0.001


def plant(*args, env=None):
    return subprocess.run(
        [str(PLANT), *map(str, args)], capture_output=True, text=True, timeout=120, env=env
    )


def open_loop(*args):
    proc = plant(*args)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


# --- the bridges: coast and brake ---------------------------------------------------------


def spin_rate(c):
    """Decay rate of a pure spin (r0 = 0) with rim damping c per wheel: I wdot = -3 l^2 c w."""
    return 3 * L * L * c / I


def test_coast_draws_no_current_and_brake_decays_at_the_shorted_motor_rate(plant_bin):
    fv, w0, half = 0.001, 2.0, PWM // 2
    sets = ["--set", f"viscous_friction_nm_s_per_rad={fv}", "--set", "load_offset_m=0"]
    sets += ["--set", f"v0=0,0,{w0}"]
    coast, _ = run_lockstep(lambda k: ([0] * 3, [0] * 3, [0] * 3), extra=sets)
    brake, _ = run_lockstep(lambda k: ([0] * 3, [half] * 3, [0] * 3), extra=sets)
    c_coast = fv / R**2
    c_brake = c_coast + 0.5 * N**2 * KE * KT / (R**2 * RA)  # shorted half of each cycle
    for k in range(1, 301):
        t = k * PERIOD
        assert list(coast.states[k].current) == [0.0, 0.0, 0.0]
        assert list(coast.states[k].voltage) == [0.0, 0.0, 0.0]
        assert coast.states[k].v[2] == pytest.approx(w0 * math.exp(-spin_rate(c_coast) * t), 1e-9)
        assert brake.states[k].v[2] == pytest.approx(w0 * math.exp(-spin_rate(c_brake) * t), 1e-9)
        # averaged over the cycle: (compare / period) (0 - k_e n w) / R
        w = np.array(brake.states[k].wheel_speed)
        np.testing.assert_allclose(brake.states[k].current, 0.5 * (-KE * N * w) / RA, rtol=1e-12)
    assert brake.states[300].v[2] < 0.8 * coast.states[300].v[2]
    # With no current the circuit takes no energy.
    assert coast.states[300].energy_electrical_j == 0.0


def test_full_brake_is_a_driven_bridge_at_zero_duty(plant_bin):
    sets = ["--set", "v0=0.3,-0.2,1.0"]
    brake, _ = run_lockstep(lambda k: ([0] * 3, [PWM] * 3, [0] * 3), extra=sets)
    driven, _ = run_lockstep(lambda k: ([0] * 3, [0] * 3, [1, 1, 1]), extra=sets)
    for k in range(301):
        assert brake.states[k].encode() == driven.states[k].encode()


# --- physical faults, open loop -----------------------------------------------------------


def test_supply_sag_settles_at_the_speed_the_sagged_supply_drives(plant_bin):
    """Equal u, no load offset: each rim settles where motor force = viscous + Coulomb friction,
    (k_t n / (r R_a)) (V u - k_e n v / r) = F_v v / r^2 + f_c."""
    u, fc = 0.6, 0.5
    base = ["--open-loop", f"{u},{u},{u}", "--set", "steps=10000", "--set", "load_offset_m=0"]
    base += ["--set", f"coulomb_friction_n={fc},{fc},{fc}"]

    def steady(volts):
        return (KT * N * volts * u / (R * RA) - fc) / (KT * KE * N**2 / (R**2 * RA) + FV / R**2)

    nominal = open_loop(*base)
    sagged = open_loop(*base, "--fault", "supply_sag:2:100:volts=9")
    np.testing.assert_allclose(nominal["rim_speed_final"], [steady(12.0)] * 3, rtol=1e-9)
    np.testing.assert_allclose(sagged["rim_speed_final"], [steady(9.0)] * 3, rtol=1e-9)
    np.testing.assert_allclose(sagged["voltage_final"], [9.0 * u] * 3, rtol=1e-15)
    ratio = sagged["wheel_speed_final"][0] / nominal["wheel_speed_final"][0]
    assert ratio == pytest.approx(steady(9.0) / steady(12.0), rel=1e-9)
    assert ratio < 9.0 / 12.0  # friction takes the same force out of less
    assert sagged["faults"] == [
        {"kind": "supply_sag", "start_s": 2.0, "duration_s": 100.0, "steps": 8000}
    ]


@pytest.mark.parametrize("v0", ["0,0,0", "0.3,-0.4,1.5"])
def test_a_stalled_wheel_keeps_its_rim_still_and_draws_the_stall_current(plant_bin, v0):
    u = [0.5, 1.0, -1.0]
    out = open_loop(
        "--open-loop",
        ",".join(map(str, u)),
        "--set",
        "steps=3000",
        "--set",
        f"v0={v0}",
        "--set",
        "load_mass_kg=26",
        "--set",
        "load_offset_m=0.3",
        "--set",
        "coulomb_friction_n=0.2,0.2,0.3",
        "--fault",
        "stall:0.5:2:wheel=0",
        "--open-loop-trace",
    )
    rim = np.array(out["trace"]["rim_speed"])  # rim[k]: at t_{k+1}
    current = np.array(out["trace"]["current"])
    encoder = np.array(out["trace"]["encoder"])  # encoder[k]: read at t_k
    assert np.isfinite(rim).all() and np.isfinite(current).all()
    # The lock takes hold within two periods (0.375 per substep, 4 substeps), then holds to 1 mm/s.
    assert np.abs(rim[501:2500, 0]).max() < 1e-3
    assert np.abs(rim[2600:, 0]).max() > 1e-2  # free again after the window
    # The shaft is still: no back-EMF, the stalled current V u / R_a; the counter stands.
    np.testing.assert_allclose(current[500:2500, 0], VS * u[0] / RA, rtol=1e-12)
    assert len(set(encoder[500:2501, 0])) == 1
    # The other wheels still drive the body.
    assert np.abs(rim[1000:2499, 1]).max() > 0.05


def test_a_load_step_scales_the_acceleration_by_the_mass_ratio(plant_bin):
    """A translation from rest (r0 = 0): M_total Xdd = K_G F, F unchanged at v = 0."""
    u = "0.5,-0.5,0"
    sets = ["--set", "load_offset_m=0"]
    ratio = (M + LOAD) / (M + LOAD + 20.0)
    plain = open_loop("--derivative", u, *sets)
    loaded = open_loop("--derivative", u, *sets, "--fault", "load_step:0:1:kg=20")
    np.testing.assert_allclose(
        loaded["xddot"][:2], np.array(plain["xddot"][:2]) * ratio, rtol=1e-12
    )
    assert loaded["xddot"][2] == plain["xddot"][2] == 0.0
    # The same over the first period of an integrated run, to the back-EMF's first-order effect.
    run = ["--open-loop", u, "--set", "steps=1", *sets]
    v_plain = open_loop(*run)["velocity_final"]
    v_loaded = open_loop(*run, "--fault", "load_step:0:1:kg=20")["velocity_final"]
    np.testing.assert_allclose(v_loaded[:2], np.array(v_plain[:2]) * ratio, rtol=1e-3)


def test_slip_passes_on_grip_times_the_net_force(plant_bin):
    # From rest only the driven wheel pushes: the body acceleration scales with its grip.
    plain = open_loop("--derivative", "0.7,0,0")
    slip = open_loop("--derivative", "0.7,0,0", "--fault", "slip:0:1:wheel=0,grip=0.2")
    np.testing.assert_allclose(slip["xddot"], 0.2 * np.array(plain["xddot"]), rtol=1e-12)
    # Every wheel slipping at one grip scales any acceleration from rest by it.
    every = [f"slip:0:1:wheel={w},grip=0.35" for w in range(3)]
    plain = open_loop("--derivative", "0.7,-0.2,0.4")
    slip = open_loop("--derivative", "0.7,-0.2,0.4", *sum((["--fault", f] for f in every), []))
    np.testing.assert_allclose(slip["xddot"], 0.35 * np.array(plain["xddot"]), rtol=1e-12)
    # A slipping wheel's motor still sees its own rim speed: the same current.
    np.testing.assert_allclose(slip["current"], plain["current"], rtol=0)


@pytest.mark.parametrize(
    "faults",
    [
        ["slip:3:5:wheel=1,grip=0.3"],
        ["stall:2:4:wheel=2", "supply_sag:1:10:volts=8"],
        ["load_step:0:100:kg=15"],
    ],
)
def test_energy_balances_hold_under_physical_faults(plant_bin, faults):
    out = open_loop(
        "--open-loop",
        "0.6,0.8,-0.4",
        "--open-loop-hz",
        "0.4",
        "--set",
        "steps=20000",
        "--set",
        "coulomb_friction_n=0.2,0.2,0.3",
        *sum((["--fault", f] for f in faults), []),
    )
    scale = out["electrical_j"]
    assert abs(out["electrical_j"] - out["joule_j"] - out["back_emf_j"]) <= 1e-9 * scale
    d_ke = out["kinetic_energy_final_j"] - out["kinetic_energy_initial_j"]
    losses = out["viscous_j"] + out["coulomb_j"] + out["contact_j"]
    mech = out["motor_mech_j"]
    # A lock's onset is a stiff transient (rate 1/substep): RK4 carries its energy to ~1e-3.
    tol = 1e-3 if any(f.startswith("stall") for f in faults) else 1e-7
    assert abs(mech - d_ke - losses) <= tol * mech
    if faults[0].startswith("load_step"):
        assert out["contact_j"] == 0.0


def test_encoder_faults_shape_the_readings_not_the_wheels(plant_bin):
    base = ["--open-loop", "0.5,0.4,-0.3", "--set", "steps=400", "--open-loop-trace"]
    true = np.array(open_loop(*base)["trace"]["encoder"])
    out = open_loop(
        *base,
        "--fault",
        "encoder_stuck:0.1:0.1:wheel=1",
        "--fault",
        "encoder_glitch:0.25:0.05:wheel=2,counts=-7000",
        "--fault",
        "encoder_noise:0.3:0.05:wheel=0,sigma=40",
    )
    seen = np.array(out["trace"]["encoder"])
    stuck, glitch, noise = (slice(100, 200), 250, slice(300, 350))
    assert (seen[stuck, 1] == true[100, 1]).all() and (true[stuck, 1] != true[100, 1]).any()
    assert seen[glitch, 2] == true[glitch, 2] - 7000
    assert seen[glitch + 1, 2] == true[glitch + 1, 2]
    jitter = seen[noise, 0] - true[noise, 0]
    assert 20 < jitter.std() < 60
    outside = np.ones(400, bool)
    outside[stuck] = outside[noise] = outside[glitch] = False
    np.testing.assert_array_equal(seen[outside], true[outside])
    # The readings only: the motion is the unfaulted run's, bit for bit.
    assert out["pose_final"] == open_loop(*base)["pose_final"]


def test_fault_noise_reproduces_with_the_seed_and_leaves_the_reading_noise_alone(plant_bin):
    base = ["--open-loop", "0.5,0.4,-0.3", "--set", "steps=300", "--open-loop-trace"]
    base += ["--set", "encoder_noise_counts=3"]

    def readings(seed, *faults):
        extra = sum((["--fault", f] for f in faults), [])
        return np.array(open_loop(*base, "--set", f"seed={seed}", *extra)["trace"]["encoder"])

    noise = "encoder_noise:0.1:0.1:sigma=25"
    a, b, c = readings(11, noise), readings(11, noise), readings(12, noise)
    np.testing.assert_array_equal(a, b)
    assert (a[100:200] != c[100:200]).any()
    # Outside the window the readings are those of the run without the fault: the reading noise
    # keeps its own stream.
    plain = readings(11)
    np.testing.assert_array_equal(a[:100], plain[:100])
    np.testing.assert_array_equal(a[200:], plain[200:])


def test_a_fault_after_the_run_changes_nothing(plant_bin):
    base = ["--open-loop", "0.9,-0.7,0.5", "--open-loop-hz", "1.3", "--set", "steps=2000"]
    base += ["--set", "coulomb_friction_n=0.2,0.2,0.3", "--open-loop-trace"]
    plain = open_loop(*base)
    # after the last step, or a window of no length
    late = open_loop(*base, "--fault", "stall:2:1:wheel=1", "--fault", "supply_sag:0.5:0")
    assert late.pop("faults") == [
        {"kind": "stall", "start_s": 2.0, "duration_s": 1.0, "steps": 0},
        {"kind": "supply_sag", "start_s": 0.5, "duration_s": 0.0, "steps": 0},
    ]
    assert plain.pop("faults") == []
    assert late == plain


# --- the command line ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "spec, cause",
    [
        ("smoke:1:1", "unknown kind 'smoke'"),
        ("drop:1", "expected KIND:START_S:DURATION_S"),
        ("drop:1:1:p=0.5:x", "expected KIND:START_S:DURATION_S"),
        ("drop:soon:1", "START_S: not a finite number"),
        ("drop:-1:1", "START_S: must be in"),
        ("drop:1:-0.5", "DURATION_S: must be in"),
        ("drop:1:inf", "DURATION_S: not a finite number"),
        ("drop:nan:1", "START_S: not a finite number"),
        ("drop:1:1:p=1.5", "p: must be in [0, 1]"),
        ("drop:1:1:ms=3", "unknown key 'ms' for drop"),
        ("drop:1:1:p=0.1,p=0.2", "key 'p' given twice"),
        ("drop:1:1:", "expected key=value"),
        ("drop:1:1:p", "expected key=value"),
        ("cut:1:1:p=1", "unknown key 'p' for cut"),
        ("delay:1:1:ms=-1", "ms: must be in [0, 60000]"),
        ("slip:1:1:wheel=3", "wheel: must be in [0, 2]"),
        ("stall:1:1:wheel=-1", "wheel: must be in [0, 2]"),
        ("encoder_noise:1:1:wheel=-2", "wheel: must be in [-1, 2]"),
        ("encoder_glitch:1:1:counts=1.5", "counts: not a whole number"),
        ("slip:1:1:grip=nan", "grip: not a finite number"),
        ("supply_sag:1:1:volts=-1", "volts: must be in"),
        ("load_step:1:1:kg=1e9", "kg: must be in"),
        ("encoder_noise:1:1:sigma=-1", "sigma: must be in"),
    ],
)
def test_a_bad_fault_is_refused_in_one_line(plant_bin, spec, cause):
    proc = plant("--open-loop", "0,0,0", "--fault", spec)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: --fault {spec}: "), proc.stderr
    assert cause in lines[0]


@pytest.mark.parametrize("spec", ["drop:0.1:1", "firmware_kill:1:1", "cut:0:1"])
def test_link_faults_need_the_lockstep(plant_bin, spec):
    for mode in ("--open-loop", "--derivative"):
        proc = plant(mode, "0,0,0", "--fault", spec)
        assert proc.returncode == 2
        cause = "a link fault needs the lock-step, not --open-loop or --derivative"
        assert proc.stderr.splitlines() == [f"error: --fault {spec}: {cause}"]


@pytest.mark.parametrize("value", ["", "xyz", "12345678901234567", "0x12", "12 "])
def test_a_malformed_session_is_refused(plant_bin, value):
    env = dict(os.environ, OMNITRACK_SESSION=value)
    proc = plant("--lcm-url", "udpm://239.255.76.67:7667?ttl=0", "--prefix", "X_", env=env)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == ["error: $OMNITRACK_SESSION: 1 to 16 hex digits"]


@pytest.mark.parametrize("value", ["-1", "1001", "2.5", "nan", "fast"])
def test_a_bad_pace_is_refused(plant_bin, value):
    proc = plant("--lcm-url", "udpm://239.255.76.67:7667?ttl=0", "--prefix", "X_", "--pace", value)
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1 and "--pace" in proc.stderr


# --- lock-step, against a responder -------------------------------------------------------


def to_int64(session):
    return session - (1 << 64) if session >= 1 << 63 else session


class Responder:
    """Answers like the firmware: each new sample once with command(seq), a repeat of the last
    seq with the same reply, an older one not at all, a clock tick (seq -1) with ACTUATORS seq -1
    at the tick's time: tick(utime, fw) -> (command, status), by default the bridges as last
    driven; keeps what the plant sends. hook(k, fw) runs after the reply to sample k (to send a
    second sender's or another session's messages)."""

    def __init__(self, url, prefix, command, steps, session=0, hook=None, before=None):
        self.t = lcmtypes.load()
        self.bus = lcm.LCM(url)
        self.prefix, self.command, self.steps = prefix, command, steps
        self.session, self.hook, self.before = to_int64(session), hook, before
        self.sensors, self.ticks, self.states, self.faults = [], [], {}, []
        self.undecodable = 0
        self.tick = None
        self.driven = ([0] * 3, [0] * 3, [0] * 3)
        self.silent = False
        self.last_seq, self.last_reply = None, None
        for channel, handler in [
            ("SENSORS", self.on_sensors),
            ("PLANT", self.on_plant),
            ("FAULT", self.on_fault),
        ]:
            # While the plant runs free it does not wait for us: a pause of ours (a garbage
            # collection) must not overflow LCM's default queue of 30 messages.
            self.bus.subscribe(prefix + channel, handler).set_queue_capacity(1 << 20)

    def actuators(self, seq, utime, command, session=None, status=0):
        a = self.t.actuators_t()
        a.utime, a.seq, a.status = utime, seq, status
        a.session = self.session if session is None else session
        a.duty_q20, a.pwm_compare, a.direction = command
        return a.encode()

    def publish(self, channel, payload):
        self.bus.publish(self.prefix + channel, payload)

    def on_sensors(self, _, data):
        try:
            s = self.t.sensors_t.decode(data)
        except ValueError:
            self.undecodable += 1
            return
        if self.silent:
            (self.ticks if s.seq == protocol.SENSORS_TICK_SEQ else self.sensors).append(s)
            return
        if s.seq == protocol.SENSORS_TICK_SEQ:
            self.ticks.append(s)
            command, status = self.tick(s.utime, self) if self.tick else (self.driven, 0)
            self.publish(
                "ACTUATORS",
                self.actuators(protocol.ACTUATORS_UNSOLICITED_SEQ, s.utime, command, status=status),
            )
            return
        self.sensors.append(s)
        if s.seq == self.last_seq:
            self.publish("ACTUATORS", self.last_reply)
            return
        if self.last_seq is not None and s.seq < self.last_seq:
            return
        if self.before:
            self.before(s.seq, self)
        self.last_seq = s.seq
        self.driven = self.command(s.seq)
        self.last_reply = self.actuators(s.seq, s.utime, self.driven)
        self.publish("ACTUATORS", self.last_reply)
        if self.hook:
            self.hook(s.seq, self)

    def on_plant(self, _, data):
        m = self.t.plant_state_t.decode(data)
        self.states[m.seq] = m
        if m.seq == self.steps:  # the bench's stop, so that the plant need not wait for it
            run = self.t.run_control_t()
            run.session, run.command = self.session, protocol.CMD_STOP
            self.publish("RUN", run.encode())

    def on_fault(self, _, data):
        f = self.t.fault_t.decode(data)
        self.faults.append(f)
        if f.kind == "firmware_kill" and f.active:
            self.silent = True  # the bench kills the firmware here


def run_lockstep(command, steps=300, extra=(), session=None, hook=None, before=None, setup=None):
    port = lcm_transport.free_udp_port()
    url, prefix = lcm_transport.lcm_url(port), f"FAULTS{port}_"
    fw = Responder(url, prefix, command, steps, session or 0, hook, before)
    fw.bus_url = url
    if setup:
        setup(fw)
    fw.bus.handle_timeout(0)  # opens the receive socket before the plant publishes
    env = {k: v for k, v in os.environ.items() if k != "OMNITRACK_SESSION"}
    if session is not None:
        env["OMNITRACK_SESSION"] = f"{session:x}"
    # every step's PLANT on the bus: the fake firmware reads the states from there
    args = ["--lcm-url", url, "--prefix", prefix, "--progress-every", "0", "--plant-every", "1"]
    args += ["--set", f"steps={steps}", "--set", f"pwm_period_counts={PWM}", *extra]
    proc = subprocess.Popen(
        [str(PLANT), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 60
    try:
        while proc.poll() is None:
            assert time.monotonic() < deadline, "the plant hangs"
            fw.bus.handle_timeout(20)
        while fw.bus.handle_timeout(20) > 0:
            pass
    finally:
        if proc.poll() is None:
            proc.kill()
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert sorted(fw.states) == list(range(steps + 1))
    fw.stdout = out.splitlines()
    lines = [ln for ln in fw.stdout if ln.startswith("result ")]
    assert len(lines) == 1, out
    return fw, json.loads(lines[0][len("result ") :])


def ramp(k):
    """A command that differs every step, so that the applied step can be read off the voltage."""
    return [0] * 3, [100 + 10 * k, 2000, 50 + k], [1, -1, 1]


def applied_step(fw, k):
    """The step whose ramp command the integration of step k applied (PLANT k+1's voltage)."""
    return round(fw.states[k + 1].voltage[0] / VS * PWM - 100) // 10


def replies_to_zero(fw):
    return sum(1 for s in fw.sensors if s.seq == 0) - 1  # start-up repeats of sample 0


def test_result_line_has_every_field(plant_bin):
    fw, res = run_lockstep(ramp, steps=50)
    assert res == {
        **res,
        "steps": 50,
        "foreign": 0,
        "malformed": 0,
        "conflicts": 0,
        "safe_commands": 0,
        "first_safe_utime": -1,
        "free_run_steps": 0,
        "faults": [],
    }
    assert {"stale_commands", "wall_s", "energy_electrical_j", "can_refused"} <= set(res)
    assert [applied_step(fw, k) for k in range(50)] == list(range(50))


def test_the_session_is_stamped_and_other_sessions_are_ignored(plant_bin):
    session = 0xDEADBEEF12345678  # above 2^63: carried as a negative int64
    other = to_int64(session ^ 1)

    def intruder(k, fw):
        if k % 2 == 0:  # a command for the next step, and a stop, from another run
            fw.publish("ACTUATORS", fw.actuators(k + 1, 0, ([0] * 3, [PWM] * 3, [0] * 3), other))
            run = fw.t.run_control_t()
            run.session, run.command = other, protocol.CMD_STOP
            fw.publish("RUN", run.encode())
        if k == 10:
            bench = fw.t.bench_info_t()
            bench.session = other
            fw.publish("BENCH", bench.encode())

    cut = ["--fault", "cut:0.051:0.001"]  # one odd step, for a FAULT message of each kind
    fw, res = run_lockstep(ramp, steps=100, session=session, hook=intruder, extra=cut)
    clean, _ = run_lockstep(ramp, steps=100, session=session, extra=cut)
    assert res["foreign"] == 50 * 2 + 1
    assert res["conflicts"] == 0
    assert all(s.session == to_int64(session) for s in fw.sensors + fw.ticks) and fw.ticks
    assert all(m.session == to_int64(session) for m in fw.states.values())
    assert [f.session for f in fw.faults] == [to_int64(session)] * 2
    for k in range(101):
        assert fw.states[k].encode() == clean.states[k].encode()


def test_replies_of_another_session_do_not_answer(plant_bin):
    port = lcm_transport.free_udp_port()
    url, prefix = lcm_transport.lcm_url(port), f"FAULTS{port}_"
    fw = Responder(url, prefix, ramp, 10, session=5)
    fw.bus.handle_timeout(0)
    env = dict(os.environ, OMNITRACK_SESSION="6")
    proc = subprocess.Popen(
        [str(PLANT), "--lcm-url", url, "--prefix", prefix, "--startup-timeout", "0.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    while proc.poll() is None:
        fw.bus.handle_timeout(20)
    _, err = proc.communicate()
    assert proc.returncode == 4
    assert err.splitlines() == ["error: lost the command of step 0: no actuators within 500 ms"]


def test_a_second_sender_conflicts_and_a_repeat_is_stale(plant_bin):
    def second(k, fw):
        duty, compare, direction = ramp(k)
        if k % 3 == 0:  # different content for the same step: another sender
            fw.publish("ACTUATORS", fw.actuators(k, 0, (duty, [PWM, 0, 0], direction)))
        elif k % 3 == 1:  # the same bytes again
            fw.publish("ACTUATORS", fw.last_reply)

    fw, res = run_lockstep(ramp, steps=90, hook=second)
    assert res["conflicts"] == 30
    assert res["stale_commands"] == 30 + replies_to_zero(fw)
    # The first command of each step is the one applied.
    assert [applied_step(fw, k) for k in range(90)] == list(range(90))


def test_telemetry_from_a_step_not_reached_is_a_conflict(plant_bin):
    def forge(k, fw):
        t = fw.t.telemetry_t()
        t.seq = k + 5 if k < 20 else k  # ahead of the plant, then the step it answers
        fw.publish("TELEMETRY", t.encode())

    _, res = run_lockstep(ramp, steps=60, hook=forge)
    assert res["conflicts"] == 20


COAST = ([0] * 3, [0] * 3, [0] * 3)
BRAKE = ([0] * 3, [PWM] * 3, [0] * 3)
TRIPPED = protocol.STATUS_FAILSAFE | protocol.STATUS_DISARMED


def test_a_cut_sends_clock_ticks_whose_replies_drive_the_bridges(plant_bin):
    """While the link is cut each step sends a tick at its time; the firmware's reply is applied
    for that period: here it trips on the 20th tick, as its watchdog would after 20 ms."""

    def tick(utime, fw):
        return (COAST, TRIPPED) if len(fw.ticks) >= 20 else (fw.driven, 0)

    fw, res = run_lockstep(
        ramp, steps=250, extra=["--fault", "cut:0.1:0.05"], setup=lambda f: setattr(f, "tick", tick)
    )
    assert [(t.seq, t.utime, list(t.encoder)) for t in fw.ticks] == [
        (-1, k * 1000, [0, 0, 0]) for k in range(100, 150)
    ]
    assert not set(received(fw)) & set(range(100, 150))
    assert res["free_run_steps"] == 50
    assert res["safe_commands"] == 31 and res["first_safe_utime"] == 119_000
    for k in range(100, 119):  # the bridges as driven: the last reply before the cut
        assert applied_step(fw, k) == 99
    for k in range(119, 150):  # the safe state, from the integration of the tick that tripped
        assert list(fw.states[k + 1].voltage) == [0.0] * 3
        assert list(fw.states[k + 1].current) == [0.0] * 3
    assert [applied_step(fw, k) for k in range(150, 250)] == list(range(150, 250))


def test_an_unsolicited_command_is_held_at_once_while_nothing_is_awaited(plant_bin):
    def trip(fw):
        def on_fault(_, data):
            f = fw.t.fault_t.decode(data)
            if f.kind == "firmware_kill" and f.active:  # its last word: the brake
                seq = protocol.ACTUATORS_UNSOLICITED_SEQ
                fw.publish("ACTUATORS", fw.actuators(seq, 0, BRAKE, status=TRIPPED))

        fw.bus.subscribe(fw.prefix + "FAULT", on_fault)

    sets = ["--set", "v0=0.2,0.1,0.3", "--fault", "firmware_kill:0.1:0.05"]
    fw, res = run_lockstep(ramp, steps=200, extra=sets, setup=trip)
    assert res["safe_commands"] == 1
    first = res["first_safe_utime"]
    assert 100_000 <= first < 200_000 and first % 1000 == 0
    j = first // 1000
    for k in range(100, j):  # the dead firmware's bridges are off: coasting
        assert list(fw.states[k + 1].current) == [0.0] * 3
    for k in range(j, 200):  # braking from the integration after it came
        assert list(fw.states[k + 1].voltage) == [0.0] * 3
        assert all(c != 0.0 for c in fw.states[k + 1].current)
    assert fw.ticks == []  # a dead firmware gets no ticks


def test_an_unsolicited_command_does_not_answer_a_sample(plant_bin):
    def before(k, fw):
        if k == 40:  # the safe state first, the reply 30 ms later
            seq = protocol.ACTUATORS_UNSOLICITED_SEQ
            fw.publish("ACTUATORS", fw.actuators(seq, 0, COAST, status=TRIPPED))
            time.sleep(0.03)

    fw, res = run_lockstep(ramp, steps=80, before=before)
    assert res["safe_commands"] == 1 and res["first_safe_utime"] == 40_000
    assert res["stale_commands"] == replies_to_zero(fw)
    # The plant waited for the reply, which came later and is applied.
    assert [applied_step(fw, k) for k in range(80)] == list(range(80))


def received(fw):
    return [s.seq for s in fw.sensors]


def test_dropped_samples_free_run_and_their_schedule_follows_the_seed(plant_bin):
    def run(seed):
        return run_lockstep(ramp, extra=["--fault", "drop:0.05:0.2:p=0.5", "--set", f"seed={seed}"])

    fw, res = run(7)
    seen = set(received(fw))
    dropped = [k for k in range(50, 250) if k not in seen]
    assert 60 < len(dropped) < 140
    assert seen >= set(range(50)) | set(range(250, 300))
    assert res["free_run_steps"] == len(dropped)
    assert [t.utime // 1000 for t in fw.ticks] == dropped  # a tick in place of each
    assert res["faults"] == [{"kind": "drop", "start_s": 0.05, "duration_s": 0.2, "steps": 200}]
    for k in dropped:  # the last command is held
        assert applied_step(fw, k) == applied_step(fw, k - 1)
    again, res_again = run(7)
    assert received(again) == received(fw) and res_again["free_run_steps"] == len(dropped)
    other, _ = run(8)
    assert set(received(other)) != seen
    begin, end = fw.faults
    assert (begin.seq, begin.active, begin.kind, begin.value, begin.wheel) == (
        50,
        1,
        "drop",
        0.5,
        -1,
    )
    assert (begin.utime, end.seq, end.active, end.utime) == (50_000, 250, 0, 250_000)


def test_a_corrupt_sample_does_not_decode_and_the_step_runs_free(plant_bin):
    fw, res = run_lockstep(ramp, extra=["--fault", "corrupt:0.05:0.05"])
    assert fw.undecodable == 50
    assert not set(received(fw)) & set(range(50, 100))
    assert [t.utime for t in fw.ticks] == [k * 1000 for k in range(50, 100)]
    assert res["free_run_steps"] == 50
    assert all(applied_step(fw, k) == 49 for k in range(50, 100))


def test_a_duplicate_sample_gets_the_same_reply_again(plant_bin):
    fw, res = run_lockstep(ramp, extra=["--fault", "duplicate:0.05:0.05"])
    seqs = received(fw)
    assert all(seqs.count(k) == 2 for k in range(50, 100))
    assert res["stale_commands"] == 50 + replies_to_zero(fw)
    assert res["conflicts"] == 0 and res["free_run_steps"] == 0


def test_a_reordered_sample_comes_late_and_is_ignored(plant_bin):
    fw, res = run_lockstep(ramp, extra=["--fault", "reorder:0.05:0.05"])
    clean, _ = run_lockstep(ramp)
    seqs = received(fw)
    late = [b for a, b in zip(seqs, seqs[1:]) if b < a]
    assert late == list(range(49, 99))
    assert res["free_run_steps"] == 0 and res["conflicts"] == 0
    for k in range(301):
        assert fw.states[k].encode() == clean.states[k].encode()


def test_a_delay_applies_each_command_late_then_drains(plant_bin):
    fw, res = run_lockstep(ramp, extra=["--fault", "delay:0.1:0.1:ms=5"])
    applied = [applied_step(fw, k) for k in range(300)]
    assert applied[:100] == list(range(100))
    assert applied[100:105] == [99] * 5  # held until the FIFO holds 5
    assert applied[105:200] == [k - 5 for k in range(105, 200)]
    # After the window the lag shrinks by a step per step: 4, 3, 2, 1, then none.
    assert applied[200:205] == [196, 198, 200, 202, 204]
    assert applied[205:] == list(range(205, 300))
    assert res["free_run_steps"] == 0


def test_a_cut_keeps_every_sample_from_the_firmware(plant_bin):
    fw, res = run_lockstep(ramp, extra=["--fault", "cut:0.05:0.1"])
    assert not set(received(fw)) & set(range(50, 150))
    assert [t.utime for t in fw.ticks] == [k * 1000 for k in range(50, 150)]
    assert res["free_run_steps"] == 100 and res["safe_commands"] == 0
    assert all(applied_step(fw, k) == 49 for k in range(50, 150))
    assert [applied_step(fw, k) for k in range(150, 300)] == list(range(150, 300))
    assert [(f.seq, f.active) for f in fw.faults] == [(50, 1), (150, 0)]
    # the same on stdout, for the bench
    assert [ln for ln in fw.stdout if ln.startswith("fault ")] == [
        "fault cut 1 50",
        "fault cut 0 150",
    ]


def test_a_killed_firmware_leaves_the_bridges_off_to_the_end(plant_bin):
    fw, res = run_lockstep(ramp, extra=["--fault", "firmware_kill:0.1:0.05"])
    assert res["free_run_steps"] == 200
    assert res["wall_s"] >= 200 * PERIOD  # nothing answers: a period of wall time per step
    assert res["faults"][0]["steps"] == 50
    assert [applied_step(fw, k) for k in range(100)] == list(range(100))
    for k in range(100, 300):  # a reset MCU's outputs are off: every wheel coasts
        assert list(fw.states[k + 1].current) == [0.0] * 3
    assert received(fw) == list(range(100)) and fw.ticks == []  # nothing goes to a dead firmware


def test_a_link_fault_never_acts_on_the_handshake(plant_bin):
    fw, res = run_lockstep(ramp, steps=20, extra=["--fault", "drop:0:0.005"])
    assert sorted(set(received(fw))) == [0] + list(range(5, 20))
    assert res["free_run_steps"] == 4
    assert res["faults"][0]["steps"] == 4
    assert (fw.faults[0].seq, fw.faults[1].seq) == (1, 5)


def test_a_window_open_at_the_end_is_closed_with_the_last_state(plant_bin):
    fw, res = run_lockstep(ramp, steps=100, extra=["--fault", "supply_sag:0.05:10"])
    assert [(f.seq, f.active, f.kind) for f in fw.faults] == [
        (50, 1, "supply_sag"),
        (100, 0, "supply_sag"),
    ]
    assert fw.faults[0].value == 9.0
    assert res["faults"][0]["steps"] == 50
    for k in range(50, 100):
        assert fw.states[k + 1].voltage[0] == pytest.approx(9.0 * (100 + 10 * k) / PWM, rel=1e-15)


def test_a_lockstep_fault_after_the_run_changes_nothing(plant_bin):
    sets = ["--set", "encoder_noise_counts=2", "--set", "seed=3"]
    late = ["--fault", "drop:1:1:p=0.5", "--fault", "encoder_noise:0.3:1", "--fault", "stall:0.3:1"]
    a, res_a = run_lockstep(ramp, extra=sets)
    b, res_b = run_lockstep(ramp, extra=[*sets, *late])
    assert [s.encode() for s in a.sensors] == [s.encode() for s in b.sensors]
    for k in range(301):
        assert a.states[k].encode() == b.states[k].encode()
    assert [f["steps"] for f in res_b["faults"]] == [0, 0, 0] and b.faults == []


@pytest.mark.parametrize("pace, flag", [(4, ["--pace", "4"]), (1, ["--realtime"])])
def test_pace_keeps_the_steps_to_the_wall_clock(plant_bin, pace, flag):
    steps = 200
    _, res = run_lockstep(ramp, steps=steps, extra=flag)
    assert res["wall_s"] >= (steps - 1) * PERIOD / pace
    # A step that nothing answers lasts a period of wall time divided by the pace.
    _, res = run_lockstep(ramp, steps=steps, extra=[*flag, "--fault", "firmware_kill:0.01:0.18"])
    assert res["free_run_steps"] == 190
    assert res["wall_s"] >= (steps - 1) * PERIOD / pace


@pytest.mark.parametrize("session, bound_s", [(7, 0.5), (0, 1.5)])
def test_a_flood_does_not_keep_the_run_open(plant_bin, session, bound_s):
    """After the last step the plant logs until the run's own traffic is quiet: another
    session's flood does not count, and this session's is cut off after a second."""
    import threading

    stop = threading.Event()

    def setup(fw):
        flood = lcm.LCM(fw.bus_url)

        def loop():
            t = fw.t.telemetry_t()
            t.session = session
            while not stop.is_set():
                flood.publish(fw.prefix + "TELEMETRY", t.encode())
                time.sleep(0.0005)

        threading.Thread(target=loop, daemon=True).start()

    t0 = time.monotonic()
    try:
        _, res = run_lockstep(ramp, steps=100, setup=setup)
    finally:
        stop.set()
    elapsed = time.monotonic() - t0
    assert elapsed < bound_s + 1.0
    if session:
        assert res["foreign"] > 0
    else:  # the run's own traffic holds the log open up to the cap
        assert res["foreign"] == 0 and elapsed >= 1.0
