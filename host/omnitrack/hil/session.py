"""The bench's messages of one run and when it sends them (docs/interfaces.md, One run): BENCH
before step 0, and BENCH, PATH (waypoint runs) and RUN start, repeated every RUN_REPEAT_S until
the plant reports step 0 answered; RUN stop once the plant has run the last step, while it still
records, so that the log holds the end of the run."""

from omnitrack.design import waypoints
from omnitrack.hil.request import Request
from omnitrack.hil.transport import Transport
from omnitrack.messages import protocol, run_fields
from omnitrack.messages.path_message import path_message
from omnitrack.messages.plan_message import plan_message

RUN_REPEAT_S = 0.25


def bench_info(types, req: Request, steps: int, seed: int, replay=(0, (), None)):
    """`replay`: the target's PWM period, its firmware options and its robot file's SHA-256,
    which the log keeps for the run's replay."""
    sc, robot = req.scenario, req.scenario.robot
    m = types.bench_info_t()
    m.pwm_period_counts = int(replay[0])
    m.firmware_options = " ".join(replay[1])
    m.robot_sha256 = replay[2] or ""
    m.scenario, m.controller, m.plant = sc.name, req.controller, req.plant
    m.seed, m.steps = seed, steps
    m.control_period_s, m.u_limit = robot.control_period_s, sc.u_limit
    m.r_weight = [[float(v) for v in row] for row in robot.R]
    m.divergence_error_m = sc.divergence_error_m
    m.robot_width_m = robot.width_m
    m.trajectory, m.t0 = sc.trajectory_code, sc.t0_s
    options = req.run_options
    for o in run_fields.OPTIONS:
        if o.log:
            setattr(m, o.name, o.lcm(options[o.name]))
    if sc.kind == "waypoints":
        segments = waypoints.build(sc.waypoints).segments
        m.path_segments = len(segments)
        m.path_duration_s = [s.duration_s for s in segments]
        m.path_x = [[float(c) for c in s.coeff[0]] for s in segments]
        m.path_y = [[float(c) for c in s.coeff[1]] for s in segments]
    if sc.door is not None:
        m.has_door = 1
        m.door_centre = list(sc.door.centre)
        m.door_heading, m.door_depth_m, m.door_width_m = (
            sc.door.heading_rad,
            sc.door.depth_m,
            sc.door.width_m,
        )
    return m


def run_control(types, req: Request, steps: int, command: int):
    sc = req.scenario
    m = types.run_control_t()
    m.command = command
    m.scenario = sc.name
    m.robust = 1 if req.controller == "robust" else 0
    m.trajectory = sc.trajectory_code
    m.t0 = sc.t0_s
    m.start_time = 0.0
    m.u_limit = sc.u_limit
    m.x0 = list(sc.start_pose)
    m.steps = steps
    options = req.run_options
    for o in run_fields.OPTIONS:
        setattr(m, o.name, o.lcm(options[o.name]))
    return m


class Session:
    """Publishes one run's configuration on its transport, driven by tick() from the bench's
    loop. The messages are encoded once, so every repeat carries the same bytes."""

    def __init__(
        self,
        transport: Transport,
        prefix: str,
        types,
        req: Request,
        steps: int,
        seed: int,
        session: int = 0,
        replay=(0, (), None),
        plan=None,
    ):
        self.transport, self.prefix = transport, prefix
        self.session = session

        def stamped(m):
            m.session = session
            return m.encode()

        self.bench = stamped(bench_info(types, req, steps, seed, replay))
        self.start = stamped(run_control(types, req, steps, protocol.CMD_RUN))
        self.stop = stamped(run_control(types, req, steps, protocol.CMD_STOP))
        sc = req.scenario
        # the path goes before each start, so the firmware holds it when the run selects it
        self.path = (
            stamped(path_message(types, sc.waypoints, f"{sc.path}: path.waypoints"))
            if sc.kind == "waypoints"
            else None
        )
        # the timing plan goes with the path, before each start
        self.plan = None if plan is None else stamped(plan_message(types, plan))
        self.next_start = 0.0
        self.configuring = False  # between begin() and the plant's first step
        self.stop_sent = False

    def begin(self) -> None:
        self.transport.publish(self.prefix + "BENCH", self.bench)
        self.configuring = True

    def tick(self, now: float, started: bool, stepped: bool) -> None:
        """`started`: the plant has seen step 0 answered; `stepped`: it has run the last step."""
        if stepped and not self.stop_sent:
            self.end()
        if self.configuring and not started and now >= self.next_start:
            if self.next_start > 0.0:
                # repeated with the start: the log needs it, and a flood may cost a datagram
                self.transport.publish(self.prefix + "BENCH", self.bench)
            if self.path is not None:
                self.transport.publish(self.prefix + "PATH", self.path)
            if self.plan is not None:
                self.transport.publish(self.prefix + "PLAN", self.plan)
            self.transport.publish(self.prefix + "RUN", self.start)
            self.next_start = now + RUN_REPEAT_S
        if self.configuring and started:
            self.configuring = False
            self.transport.release()

    def end(self) -> None:
        """Sends the stop, once."""
        if not self.stop_sent:
            self.transport.publish(self.prefix + "RUN", self.stop)
            self.stop_sent = True
            if not self.configuring:
                self.transport.release()
