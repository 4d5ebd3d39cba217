"""A stand-in for the firmware process in bench tests: the double-precision control law of
docs/interfaces.md with encoder odometry, speaking the bench protocol over LCM.

usage: python standin_firmware.py --lcm-url URL --prefix PREFIX [--drop-step K] [--skip-ahead K]

--drop-step K never answers step K (a lost command); --skip-ahead K answers step K with
seq K + 1 (an out-of-order command).
"""

import argparse
import math
import sys
from pathlib import Path

import lcm
import numpy as np

from omnitrack.design import model, trajectories
from omnitrack.design.robot import load_robot
from omnitrack.design.synthesis import synthesise
from omnitrack.hil.board import Board
from omnitrack.hil.target import StandinTarget
from omnitrack.messages import lcmtypes, protocol

ROOT = Path(__file__).resolve().parents[2]


def path_names():
    """run_control_t.trajectory -> path name."""
    return {
        protocol.TRAJ_ROSE: "rose",
        protocol.TRAJ_ASTROID: "astroid",
        protocol.TRAJ_CIRCLE: "circle",
        protocol.TRAJ_PATH: "waypoints",
    }


def rz_inv(theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


class Controller:
    def __init__(self, robot, board: Board, types, bus, prefix, drop_step=None, skip_ahead=None):
        self.robot, self.t, self.bus, self.prefix = robot, types, bus, prefix
        self.pwm = board.pwm_period_counts
        self.path_names = path_names()
        self.drop_step, self.skip_ahead = drop_step, skip_ahead
        self.split = model.nominal_split(robot)
        self.k_h = synthesise(robot).K_H
        self.m_per_count = 2 * math.pi * robot.wheel_radius_m / robot.encoder_counts_per_rev
        self.config = None
        self.last_seq = None
        self.last_reply = None
        self.segments = []

    def on_run(self, channel, data):
        msg = self.t.run_control_t.decode(data)
        if msg.command == protocol.CMD_STOP:
            raise SystemExit(0)
        key = (
            msg.scenario,
            msg.robust,
            msg.trajectory,
            msg.t0,
            msg.u_limit,
            tuple(msg.x0),
            msg.steps,
        )
        if self.config == key:
            return
        self.config = key
        self.robust, self.path, self.t0 = bool(msg.robust), self.path_names[msg.trajectory], msg.t0
        self.u_limit = msg.u_limit
        self.x = np.array(msg.x0, dtype=float)
        self.v = np.zeros(3)
        self.counts = None
        self.last_seq = None

    def on_path(self, channel, data):
        m = self.t.path_t.decode(data)
        self.segments = [
            (
                m.duration_us[k] * 1e-6,
                np.array([m.x_q20[k], m.y_q20[k], m.th_q20[k]], dtype=float) / 2**20,
            )
            for k in range(m.n_segments)
        ]

    def path_point(self, t):
        """X_d, Xdot_d, Xddot_d of the uploaded segments; at rest before and after them."""
        begin = 0.0
        for duration, c in self.segments:
            if t < begin + duration:
                u = max(0.0, (t - begin) / duration)
                j = np.arange(6)
                x = c @ u**j
                v = c[:, 1:] @ (j[1:] * u ** (j[1:] - 1)) / duration
                a = c[:, 2:] @ (j[2:] * (j[2:] - 1) * u ** (j[2:] - 2)) / duration**2
                return x, v, a
            begin += duration
        return self.segments[-1][1].sum(axis=1), np.zeros(3), np.zeros(3)

    def on_sensors(self, channel, data):
        if self.config is None:
            return
        msg = self.t.sensors_t.decode(data)
        if msg.seq == self.drop_step:
            return
        if msg.seq == self.last_seq:
            for ch, payload in self.last_reply:
                self.bus.publish(ch, payload)
            return
        self.last_seq = msg.seq
        period = self.robot.control_period_s
        counts = np.array(msg.encoder, dtype=np.int64)
        if self.counts is not None:
            delta = ((counts - self.counts + 2**31) % 2**32) - 2**31
            rim = delta * self.m_per_count / period
            self.v = np.array(
                [
                    [math.cos(self.x[2]), -math.sin(self.x[2]), 0],
                    [math.sin(self.x[2]), math.cos(self.x[2]), 0],
                    [0, 0, 1],
                ]
            ) @ (self.split["KIN_INV"] @ rim)
            self.x = self.x + self.v * period
        self.counts = counts
        t = msg.utime * 1e-6
        if self.path == "waypoints":
            xd, vd, ad = self.path_point(t)
        else:
            xd, vd, ad = (a[0] for a in trajectories.evaluate(self.path, np.array([t]), self.t0))
        e = xd - self.x
        e[2] = (e[2] + math.pi) % (2 * math.pi) - math.pi
        e_dot = vd - self.v
        chi = np.concatenate([e, e_dot])
        acc = ad + self.robot.kd * e_dot + self.robot.kp * e
        back = rz_inv(self.x[2])
        u_h = self.split["M1"] @ back @ (self.k_h @ chi) if self.robust else np.zeros(3)
        u = (
            self.split["M1"] @ back @ acc
            + self.split["M2V"] @ back @ self.v
            + self.split["M2W"] * self.v[2] ** 2
            + u_h
        )
        duty = np.clip(u, -self.u_limit, self.u_limit)
        pwm = self.pwm
        act = self.t.actuators_t()
        act.utime, act.seq = msg.utime, msg.seq + (msg.seq == self.skip_ahead)
        act.duty_q20 = [int(round(d * 2**20)) for d in duty]
        act.pwm_compare = [min(pwm, int(round(abs(d) * pwm))) for d in duty]
        act.direction = [int(np.sign(d)) for d in duty]
        tel = self.t.telemetry_t()
        tel.utime, tel.seq = msg.utime, msg.seq
        tel.x_d, tel.v_d, tel.a_d = list(xd), list(vd), list(ad)
        tel.x_est, tel.v_est, tel.e = list(self.x), list(self.v), list(e)
        tel.u, tel.u_h, tel.duty = list(u), list(u_h), list(duty)
        act.session = tel.session = msg.session  # the run's, as the plant stamped it
        self.last_reply = [
            (self.prefix + "ACTUATORS", act.encode()),
            (self.prefix + "TELEMETRY", tel.encode()),
        ]
        for ch, payload in self.last_reply:
            self.bus.publish(ch, payload)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lcm-url", required=True)
    ap.add_argument("--prefix", required=True)
    ap.add_argument("--robot", default=str(ROOT / "gains" / "paper_robot.toml"))
    ap.add_argument("--drop-step", type=int)
    ap.add_argument("--skip-ahead", type=int)
    args = ap.parse_args()
    bus = lcm.LCM(args.lcm_url)
    ctl = Controller(
        load_robot(args.robot),
        StandinTarget().board(),
        lcmtypes.load(),
        bus,
        args.prefix,
        args.drop_step,
        args.skip_ahead,
    )
    bus.subscribe(args.prefix + "RUN", ctl.on_run)
    bus.subscribe(args.prefix + "SENSORS", ctl.on_sensors)
    bus.subscribe(args.prefix + "PATH", ctl.on_path)
    try:
        while True:
            bus.handle()
    except (SystemExit, KeyboardInterrupt):
        return 0


if __name__ == "__main__":
    sys.exit(main())
