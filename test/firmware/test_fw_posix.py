"""The posix port (build/firmware/posix/omnitrack-fw) driven over LCM like the bench drives it:
its replies must echo the sample they answer, carry the core's control law (checked against
control.reference_u and trajectories.py in double precision) and follow the run configuration."""

import subprocess
import time

import lcm
import numpy as np
import pytest

from fw_testlib import FW_BUILD
from omnitrack.design import control, trajectories
from omnitrack.hil.board import beside
from omnitrack.hil.lcm_transport import free_udp_port, lcm_url, wait_listening
from omnitrack.messages import lcmtypes, protocol

FW = FW_BUILD / "posix" / "omnitrack-fw"
REPLY_TIMEOUT_S = 10.0  # liveness only: a lost reply fails, a slow one does not
RESEND_MS = 100  # the first messages may precede the firmware's multicast join


@pytest.fixture(scope="module")
def types():
    return lcmtypes.load()  # the Python code lcm-gen wrote into build/ from hil/msg


NO_SUPERVISOR = ("--link-timeout-ms", "0", "--stall-ms", "0", "--track-error-mm", "0")


class Bench:
    """A minimal lock-step partner: sends samples and collects the firmware's replies."""

    def __init__(self, types):
        assert FW.exists(), f"{FW} is not built"
        self.t = types
        self.port = free_udp_port()
        self.url = lcm_url(self.port)
        self.prefix = f"FWTEST{self.port}_"
        self.lc = lcm.LCM(self.url)
        self.act, self.tel = {}, {}
        self.pending = []  # configuration messages not yet known to have arrived
        self.lc.subscribe(self.prefix + "ACTUATORS", self._on_act)
        self.lc.subscribe(self.prefix + "TELEMETRY", self._on_tel)
        self.proc = subprocess.Popen(
            # Samples paced by hand, from wheels that never turn: no link watchdog, and no
            # stall or tracking bound (the supervisor's own tests: test_ot_safety.c,
            # test/hil/test_hil_faults.py).
            [str(FW), "--lcm-url", self.url, "--prefix", self.prefix, *NO_SUPERVISOR],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert wait_listening(self.proc, self.port, 10.0), "firmware did not subscribe"

    def _on_act(self, ch, data):
        m = self.t.actuators_t.decode(data)
        self.act.setdefault(m.seq, []).append((m, data))

    def _on_tel(self, ch, data):
        m = self.t.telemetry_t.decode(data)
        self.tel.setdefault(m.seq, []).append(m)

    def run(
        self,
        trajectory=None,
        t0=150.0,
        start=0.0,
        robust=1,
        u_limit=1.0,
        x0=(0.0, 0.0, 0.0),
        scenario="t",
    ):
        if trajectory is None:
            trajectory = protocol.TRAJ_ROSE
        m = self.t.run_control_t()
        m.command, m.scenario, m.robust = protocol.CMD_RUN, scenario, robust
        m.trajectory = trajectory
        m.t0, m.start_time, m.u_limit, m.x0, m.steps = t0, start, u_limit, list(x0), 1000
        self._configure("RUN", m.encode())

    def _configure(self, channel, payload):
        # Like the bench, repeat configuration until the firmware answers a sample.
        self.pending.append((self.prefix + channel, payload))
        self.lc.publish(self.prefix + channel, payload)

    def path(self, durations, coeff):
        m = self.t.path_t()
        m.n_segments = len(durations)
        m.duration_us = [int(d) for d in durations]
        m.x_q20 = [[int(v) for v in c[0]] for c in coeff]
        m.y_q20 = [[int(v) for v in c[1]] for c in coeff]
        m.th_q20 = [[int(v) for v in c[2]] for c in coeff]
        self._configure("PATH", m.encode())

    def step(self, seq, utime, counts, armed=True):
        """Sends sample seq and returns the reply. Until a reply is armed (or, with armed=False,
        until the first reply), the pending configuration and the sample are sent again."""
        m = self.t.sensors_t()
        m.utime, m.seq, m.encoder = utime, seq, [int(c) for c in counts]
        deadline = time.monotonic() + REPLY_TIMEOUT_S
        while True:
            n_act, n_tel = len(self.act.get(seq, [])), len(self.tel.get(seq, []))
            self.lc.publish(self.prefix + "SENSORS", m.encode())
            while len(self.act.get(seq, [])) <= n_act or len(self.tel.get(seq, [])) <= n_tel:
                assert time.monotonic() < deadline, f"no reply to seq {seq}: {self.proc.poll()}"
                if self.lc.handle_timeout(RESEND_MS) == 0:
                    break
            got = len(self.act.get(seq, [])) > n_act and len(self.tel.get(seq, [])) > n_tel
            if got and (not armed or not self.act[seq][-1][0].status & protocol.STATUS_DISARMED):
                break
            assert time.monotonic() < deadline, f"no armed reply to seq {seq}"
            for ch, payload in self.pending:
                self.lc.publish(ch, payload)
            self.lc.handle_timeout(RESEND_MS)
        if armed:
            self.pending = []
        return self.act[seq][-1][0], self.tel[seq][-1]

    def stop(self):
        m = self.t.run_control_t()
        m.command, m.scenario, m.x0 = protocol.CMD_STOP, "", [0.0, 0.0, 0.0]
        self.lc.publish(self.prefix + "RUN", m.encode())
        return self.proc.wait(timeout=10)

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def bench(types):
    b = Bench(types)
    yield b
    b.close()


def settle(bench):
    """Gives the firmware a moment to take in a RUN or PATH before the next sample; step()
    resends the configuration anyway until a reply shows it arrived."""
    bench.lc.handle_timeout(50)


def check_law(robot, k_h, tel, act, robust, u_limit):
    u_ref, uh_ref = control.reference_u(
        robot, tel.x_est, tel.v_est, tel.x_d, tel.v_d, tel.a_d, robust, k_h=k_h
    )
    assert np.abs(np.array(tel.u) - u_ref).max() <= 5e-4
    assert np.abs(np.array(tel.u_h) - uh_ref).max() <= 5e-4
    duty = np.array(act.duty_q20) / 2**20
    np.testing.assert_array_equal(duty, np.array(tel.duty))
    np.testing.assert_allclose(duty, np.clip(tel.u, -u_limit, u_limit), atol=2**-20)
    period = beside(FW).pwm_period_counts
    np.testing.assert_array_equal(
        act.pwm_compare, np.minimum(period, np.round(np.abs(duty) * period))
    )
    np.testing.assert_array_equal(act.direction, np.sign(duty))


def test_rose_run_answers_every_sample_with_the_control_law(bench, robot, k_h):
    x0 = (5.0, -1.0, 0.0)  # erratum 9: the rose starts off the path
    bench.run(trajectory=protocol.TRAJ_ROSE, t0=150.0, robust=1, x0=x0)
    settle(bench)
    rng = np.random.default_rng(1)
    counts = np.array([2**31 - 300, -(2**31) + 7, 12345], dtype=np.int64)
    t_ms = 0
    for seq in range(300):
        act, tel = bench.step(seq, t_ms * 1000, counts)
        assert act.seq == seq and act.utime == t_ms * 1000 and tel.seq == seq
        check_law(robot, k_h, tel, act, True, 1.0)
        xd, vd, ad = (a[0] for a in trajectories.rose(np.array([t_ms * 1e-3]), 150.0))
        np.testing.assert_allclose(tel.x_d, xd, atol=1e-5)
        np.testing.assert_allclose(tel.v_d, vd, atol=1e-5)
        np.testing.assert_allclose(tel.a_d, ad, atol=3e-5)
        assert act.status & protocol.STATUS_DISARMED == 0  # armed
        if seq == 0:
            np.testing.assert_allclose(tel.x_est, x0, atol=1e-6)
        # Wheels turning, counters wrapping through the int32 limits.
        counts = ((counts + rng.integers(-40, 41, 3) + 2**31) % 2**32) - 2**31
        t_ms += 1
    assert abs(np.array(bench.tel[299][0].x_est) - x0).max() > 1e-4  # the odometry moved


def test_repeated_sample_gets_the_same_reply_and_repeated_run_is_ignored(bench):
    bench.run(trajectory=protocol.TRAJ_ASTROID, t0=150.0, x0=(3.0, -1.0, 0.0))
    settle(bench)
    bench.step(0, 0, [0, 0, 0])
    a1, _ = bench.step(1, 1000, [50, -20, 10])
    bench.run(
        trajectory=protocol.TRAJ_ASTROID, t0=150.0, x0=(3.0, -1.0, 0.0)
    )  # the bench repeats RUN: no reset
    settle(bench)
    a1b, _ = bench.step(1, 1000, [50, -20, 10])
    assert bench.act[1][0][1] == bench.act[1][1][1]  # byte-identical
    a2, t2 = bench.step(2, 2000, [100, -40, 20])
    assert t2.status & protocol.STATUS_ERR_SEQ == 0  # no sequence gap
    _, t4 = bench.step(4, 4000, [200, -80, 40])  # seq 3 lost
    assert t4.status & protocol.STATUS_ERR_SEQ
    assert t4.status & protocol.STATUS_DISARMED == 0  # reported, not disarmed


def test_baseline_and_lifted_limit(bench, robot, k_h):
    bench.run(trajectory=protocol.TRAJ_ROSE, t0=150.0, robust=0, u_limit=3.0, x0=(5.0, -1.0, 0.0))
    settle(bench)
    saw_over_one = False
    for seq in range(50):
        act, tel = bench.step(seq, seq * 1000, [0, 0, 0])
        check_law(robot, k_h, tel, act, False, 3.0)
        assert list(tel.u_h) == [0.0, 0.0, 0.0]
        saw_over_one |= bool(np.abs(act.duty_q20).max() > 2**20)
    assert saw_over_one, "the lifted limit was never exercised"


def test_uploaded_path(bench, robot, k_h):
    # One straight 2 s segment from (1, 2) to (3, 2) with heading 0 -> 1 rad, then a 1 s hold.
    q = 2**20
    coeff = [
        [[1 * q, 2 * q, 0, 0, 0, 0], [2 * q, 0, 0, 0, 0, 0], [0, q, 0, 0, 0, 0]],
        [[3 * q, 0, 0, 0, 0, 0], [2 * q, 0, 0, 0, 0, 0], [q, 0, 0, 0, 0, 0]],
    ]
    bench.path([2_000_000, 1_000_000], coeff)
    settle(bench)
    bench.run(trajectory=protocol.TRAJ_PATH, start=0.5, x0=(1.0, 2.0, 0.0))
    settle(bench)
    for seq, t in enumerate([0.0, 0.5, 1.5, 2.5, 3.0]):
        act, tel = bench.step(seq, int(t * 1e6), [0, 0, 0])
        tau = min(max(t - 0.5, 0.0), 2.0)
        np.testing.assert_allclose(tel.x_d, [1 + tau, 2.0, tau / 2], atol=2e-6)
        moving = 0.0 <= t - 0.5 < 2.0
        np.testing.assert_allclose(tel.v_d, [1.0, 0.0, 0.5] if moving else [0, 0, 0], atol=2e-6)
        check_law(robot, k_h, tel, act, True, 1.0)


def test_waypoints_without_a_path_are_refused(bench):
    bench.run(trajectory=protocol.TRAJ_PATH, x0=(0.0, 0.0, 0.0))
    settle(bench)
    act, tel = bench.step(0, 0, [0, 0, 0], armed=False)
    assert act.status & protocol.STATUS_DISARMED  # disarmed
    assert list(act.duty_q20) == [0, 0, 0] and list(act.pwm_compare) == [0, 0, 0]


def test_path_after_its_run_takes_effect(bench):
    q = 2**20
    bench.run(trajectory=protocol.TRAJ_PATH, x0=(0.0, 0.0, 0.0))
    settle(bench)
    act, _ = bench.step(0, 0, [0, 0, 0], armed=False)
    assert act.status & protocol.STATUS_DISARMED  # no path yet: disarmed
    bench.path([1_000_000], [[[0, q, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]])
    settle(bench)
    act, tel = bench.step(1, 500_000, [0, 0, 0])
    assert act.status & protocol.STATUS_DISARMED == 0
    np.testing.assert_allclose(tel.x_d, [0.5, 0.0, 0.0], atol=2e-6)


def test_stop_ends_the_process(bench):
    bench.run()
    settle(bench)
    bench.step(0, 0, [0, 0, 0])
    assert bench.stop() == 0


def test_command_line_errors():
    assert FW.exists()
    for args in ([], ["--lcm-url"], ["--prefix", "X"], ["--bogus", "1"]):
        res = subprocess.run([str(FW), *args], capture_output=True, text=True, timeout=10)
        assert res.returncode == 2 and res.stderr.startswith("error: "), args
