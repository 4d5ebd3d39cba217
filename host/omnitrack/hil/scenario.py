"""Scenario files (hil/scenarios/*.toml): the path, its limits, and the true plant of a run.

A run's true parameters are the robot file's values, overridden by the chosen plant set
(hil/plants.toml, or [plants.NAME] in the scenario), then by the scenario's [sensing], then by
the run's own overrides; the PWM period is the target board's. The shared plant sets are the
project's hil/plants.toml, wherever the command runs. A relative path in a scenario (its robot
file) is taken as omnitrack.project.named_in says: from the project's directory in the
project's own scenarios, from the current directory in any other.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np

from omnitrack import project, tomlfile
from omnitrack.design import feasibility, trajectories, waypoints
from omnitrack.design import robot as robot_file
from omnitrack.design.robot import Robot
from omnitrack.errors import InputError
from omnitrack.hil.faults import Failsafe, Fault, parse_failsafe, parse_faults
from omnitrack.messages import protocol

PLANTS_FILE = project.path("hil", "plants.toml")
KINDS = ("rose", "astroid", "circle", "waypoints")
CONTROLLERS = ("robust", "nonrobust")
SEED_MAX = 2**31 - 1  # bench_info_t.seed is an int32

# Plant parameters taken from the robot file (same names in the plant's --set interface).
ROBOT_KEYS = (
    "mass_kg",
    "load_mass_kg",
    "load_offset_m",
    "load_angle_rad",
    "inertia_kgm2",
    "wheel_distance_m",
    "armature_resistance_ohm",
    "back_emf_v_s_per_rad",
    "torque_constant_nm_per_a",
    "gear_ratio",
    "wheel_inertia_kgm2",
    "viscous_friction_nm_s_per_rad",
    "supply_voltage_v",
    "wheel_radius_m",
    "control_period_s",
    "encoder_counts_per_rev",
)
# Keys a plant set or [sensing] may give besides those.
PLANT_ONLY_KEYS = {
    "coulomb_friction_n": 3,
    "coulomb_smoothing_mps": 0,
    "include_wheel_inertia": 0,
    "substeps": 0,
    "encoder_noise_counts": 0,
    "divergence_radius_m": 0,
}


LINKS = ("lcm", "can")  # the transports a scenario may name
U_LIMIT_MAX = 2047.0  # |u| limits the firmware takes: (0, 2047] in Q11.20
T0_MIN_S, T0_MAX_S = 1.0, 2**31 / 1e6  # t0 of the rose and astroid: [1 s, 2^31 us)
NEED_RATE_HZ = 1000.0  # samples of the path per second for its feasibility
NEED_SAMPLES_MAX = 500_000


@dataclasses.dataclass(frozen=True)
class Door:
    centre: tuple
    heading_rad: float
    depth_m: float
    width_m: float


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A loaded scenario. A run never changes it: its seed and plant overrides are the run's."""

    path: Path
    name: str
    source: str
    robot: Robot
    default_plant: str
    kind: str
    t0_s: float
    duration_s: float
    start_pose: tuple
    u_limit: float
    seed: int
    sensing: dict
    plants: dict
    divergence_error_m: float
    door: Door | None
    waypoints: list
    paper: dict
    link: str = "lcm"  # the bus a run takes unless told otherwise (scenario.link)
    time_scaling: bool = (
        False  # [path] time_scaling: the path's clock slows while |u| would pass the limit
    )
    faults: tuple[Fault, ...] = ()  # [[faults]]: injected, with their expected outcomes
    failsafe: Failsafe = Failsafe()  # [failsafe]: the supervisor's settings for the run

    @property
    def trajectory_code(self) -> int:
        """run_control_t.trajectory for this path (protocol TRAJ_*)."""
        return {
            "rose": protocol.TRAJ_ROSE,
            "astroid": protocol.TRAJ_ASTROID,
            "circle": protocol.TRAJ_CIRCLE,
            "waypoints": protocol.TRAJ_PATH,
        }[self.kind]

    def desired(self, t):
        """X_d, Xdot_d, Xddot_d ((N, 3) each) of the path at the times t, in double precision."""
        if self.kind == "waypoints":
            return waypoints.build(self.waypoints).evaluate(t)
        return trajectories.evaluate(self.kind, t, self.t0_s)

    def need(self, plant: str, overrides=None, duration_s=None) -> feasibility.Need:
        """The peak |u| the path's feedforward needs on the true plant over the run, sampled at
        1 kHz (at most NEED_SAMPLES_MAX samples, however long the run)."""
        duration = self.duration_s if duration_s is None else duration_s
        n = min(NEED_SAMPLES_MAX, max(2, int(round(duration * NEED_RATE_HZ)) + 1))
        t = np.linspace(0.0, duration, n)
        X, V, A = self.desired(t)
        return feasibility.true_need(self.robot, self.true_parameters(plant, overrides), X, V, A, t)

    def steps(self, duration_s=None) -> int:
        duration = self.duration_s if duration_s is None else duration_s
        return max(1, int(round(duration / self.robot.control_period_s)))

    def check_plant(self, plant: str) -> None:
        if plant not in self.plants:
            raise InputError(
                f"{self.path}: unknown plant '{plant}' (known: {', '.join(sorted(self.plants))})"
            )

    def true_parameters(self, plant: str, overrides=None) -> dict:
        """The true physical parameters of a run on the plant set `plant`: the robot file's,
        then the plant set's, the scenario's [sensing] and `overrides` (from check_overrides)."""
        self.check_plant(plant)
        params = {key: getattr(self.robot, key) for key in ROBOT_KEYS}
        params.update(self.plants[plant])
        params.update(self.sensing)
        params.update(overrides or {})
        return params

    def plant_params(
        self, plant: str, *, pwm_period_counts: int, seed: int | None = None, overrides=None
    ) -> dict:
        """The full set of true parameters of a run on the plant set `plant`, as the plant's
        --set values; `overrides` (from check_overrides) come last."""
        params = self.true_parameters(plant, overrides)
        params["pwm_period_counts"] = pwm_period_counts
        params["x0"] = list(self.start_pose)
        params["u_limit"] = self.u_limit
        params["seed"] = self.seed if seed is None else seed
        return params


def check_seed(seed, where: str = "seed") -> int:
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise InputError(f"{where}: must be an integer in 0..{SEED_MAX}, got {seed!r}")
    return seed


def check_overrides(overrides) -> dict:
    """A run's plant overrides {key: number or list}, checked as a plant set's keys are."""
    if not isinstance(overrides, dict):
        raise InputError(f"plant overrides must be a mapping of keys to values, got {overrides!r}")
    return _plant_values("plant override", "", overrides)


def _fail(path, key, why):
    raise InputError(f"{path}: {key}: {why}")


def _table(data, path, key, required=True):
    value = data.get(key)
    if value is None:
        if required:
            _fail(path, key, "missing table")
        return {}
    if not isinstance(value, dict):
        _fail(path, key, "must be a table")
    return value


def _number(path, key, value, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(path, key, f"must be a finite number, got {value!r}")
    if positive and value <= 0:
        _fail(path, key, f"must be > 0, got {value}")
    return float(value)


def _numbers(path, key, value, n):
    if not isinstance(value, list) or len(value) != n:
        _fail(path, key, f"must be a list of {n} numbers")
    return tuple(_number(path, key, v) for v in value)


def _plant_set(path, name, table):
    if not isinstance(table, dict):
        _fail(path, f"plants.{name}", "must be a table")
    return _plant_values(path, f"plants.{name}.", table)


def _plant_values(path, prefix, table):
    out = {}
    for key, value in table.items():
        where = f"{prefix}{key}"
        if key in PLANT_ONLY_KEYS and PLANT_ONLY_KEYS[key]:
            out[key] = list(_numbers(path, where, value, PLANT_ONLY_KEYS[key]))
        elif key in PLANT_ONLY_KEYS or key in ROBOT_KEYS:
            out[key] = _number(path, where, value)
        else:
            _fail(path, where, "unknown plant parameter")
    return out


def shared_plants(plants_file: Path = PLANTS_FILE) -> dict:
    data = tomlfile.load(plants_file)
    return {name: _plant_set(plants_file, name, table) for name, table in data.items()}


def load_scenario(path, plants_file: Path = PLANTS_FILE) -> Scenario:
    path = Path(path)
    data = tomlfile.load(path)
    head = _table(data, path, "scenario")
    for key in ("name", "source", "robot"):
        if not isinstance(head.get(key), str):
            _fail(path, f"scenario.{key}", "must be a string")
    robot = robot_file.load_robot(project.named_in(head["robot"], path))

    p = _table(data, path, "path")
    kind = p.get("kind")
    if kind not in KINDS:
        _fail(path, "path.kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    duration = _number(path, "path.duration_s", p.get("duration_s"), positive=True)
    t0 = _number(path, "path.t0_s", p.get("t0_s", duration), positive=True)
    start = _numbers(path, "path.start_pose", p.get("start_pose"), 3)
    time_scaling = p.get("time_scaling", False)
    if not isinstance(time_scaling, bool):
        _fail(path, "path.time_scaling", f"must be true or false, got {time_scaling!r}")
    waypoints = []
    if kind == "waypoints":
        raw = p.get("waypoints")
        if not isinstance(raw, list) or len(raw) < 2:
            _fail(
                path,
                "path.waypoints",
                "must list at least two [t, x, y, theta, xdot, ydot, thetadot] rows",
            )
        waypoints = [_numbers(path, "path.waypoints", w, 7) for w in raw]
        times = [w[0] for w in waypoints]
        if times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:])):
            _fail(path, "path.waypoints", "times must start at 0 and increase")

    act = _table(data, path, "actuator")
    u_limit = _number(path, "actuator.u_limit", act.get("u_limit"), positive=True)
    # The firmware's own limits (ot_control_set_limit_q20, ot_traj_init): refused here, not as
    # a run that answers every step disarmed.
    if u_limit > U_LIMIT_MAX:
        _fail(
            path,
            "actuator.u_limit",
            f"must be at most {U_LIMIT_MAX} (the firmware's range), got {u_limit}",
        )
    if kind in ("rose", "astroid") and not (T0_MIN_S <= t0 < T0_MAX_S):
        _fail(
            path,
            "path.t0_s",
            f"must lie in [{T0_MIN_S:g}, {T0_MAX_S:g}) s (the firmware's range), got {t0}",
        )

    sensing = _table(data, path, "sensing", required=False)
    sensing = _plant_set(path, "sensing", sensing) if sensing else {}
    seed = check_seed(head.get("seed", 1), f"{path}: scenario.seed")

    plants = shared_plants(plants_file)
    for name, table in _table(data, path, "plants", required=False).items():
        plants[name] = _plant_set(path, name, table)
    link = head.get("link", "lcm")
    if link not in LINKS:
        _fail(path, "scenario.link", f"must be one of {', '.join(LINKS)}, got {link!r}")
    default_plant = head.get("default_plant", "changed")
    if default_plant not in plants:
        _fail(path, "scenario.default_plant", f"unknown plant '{default_plant}'")

    limits = _table(data, path, "limits", required=False)
    divergence = _number(
        path, "limits.divergence_error_m", limits.get("divergence_error_m", 3.0), positive=True
    )
    door = None
    if "door" in data:
        d = _table(data, path, "door")
        door = Door(
            centre=_numbers(path, "door.centre", d.get("centre"), 2),
            heading_rad=_number(path, "door.heading_rad", d.get("heading_rad")),
            depth_m=_number(path, "door.depth_m", d.get("depth_m"), positive=True),
            width_m=_number(path, "door.width_m", d.get("width_m"), positive=True),
        )
    return Scenario(
        path=path,
        name=head["name"],
        source=head["source"],
        robot=robot,
        default_plant=default_plant,
        kind=kind,
        t0_s=t0,
        duration_s=duration,
        start_pose=start,
        u_limit=u_limit,
        seed=seed,
        sensing=sensing,
        plants=plants,
        divergence_error_m=divergence,
        door=door,
        waypoints=waypoints,
        paper=_table(data, path, "paper", required=False),
        link=link,
        time_scaling=time_scaling,
        faults=parse_faults(path, data.get("faults")),
        failsafe=parse_failsafe(path, data.get("failsafe")),
    )
