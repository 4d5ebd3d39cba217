"""Scenario files (hil/scenarios/*.toml): the path, its limits, and the true plant of a run.

A run's true parameters are the robot file's values, overridden by the chosen plant set
(hil/plants.toml, or [plants.NAME] in the scenario), then by the scenario's [sensing], then by
the run's own overrides; the PWM period is the target board's. The shared plant sets are the
project's hil/plants.toml, wherever the command runs. A relative path in a scenario (its robot
file) is taken as omnitrack.project.named_in says: from the project's directory in the
project's own scenarios, from the current directory in any other.
"""

import dataclasses
import re
from pathlib import Path

import numpy as np

from omnitrack import project, tomlfile
from omnitrack.design import feasibility, ranges, trajectories, waypoints
from omnitrack.design import robot as robot_file
from omnitrack.design.robot import Robot
from omnitrack.errors import InputError
from omnitrack.hil import scenario_path
from omnitrack.hil.faults import Failsafe, Fault, check_windows, parse_failsafe, parse_faults
from omnitrack.hil.plant_sets import (
    PLANT_ONLY_KEYS,
    PLANTS_FILE,
    ROBOT_KEYS,
    check_overrides,
    plant_set,
    shared_plants,
)
from omnitrack.messages import protocol, run_fields

__all__ = [
    "CONTROLLERS",
    "PLANT_ONLY_KEYS",
    "ROBOT_KEYS",
    "SEED_MAX",
    "Scenario",
    "check_overrides",
    "check_seed",
    "design_of",
    "load_scenario",
]
KINDS = scenario_path.KINDS
DURATION_MAX_S = scenario_path.DURATION_MAX_S

SCENARIOS_DIR = project.path("hil", "scenarios")  # the project's own, named by their stems
_SCENARIO_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,127}")
CONTROLLERS = ("robust", "nonrobust")
SEED_MAX = 2**31 - 1  # bench_info_t.seed is an int32
LINKS = ("lcm", "can")  # the transports a scenario may name
# |u| limits the firmware takes: (0, 2047] in Q11.20, at least one LSB (a smaller one rounds to 0)
U_LIMIT = ranges.Range(2**-20, 2047.0)
NEED_RATE_HZ = 1000.0  # samples of the path per second for its feasibility
NEED_SAMPLES_MAX = 500_000
# The keys of each table; [sensing] and [plants.NAME] take plant parameters (plant_sets), and
# [paper] the paper's figures, as notes.
TABLES = {
    "scenario": ("name", "source", "robot", "default_plant", "seed", "link"),
    "path": scenario_path.KEYS,
    "actuator": ("u_limit",),
    "sensing": None,
    "plants": None,
    "limits": ("divergence_error_m",),
    "door": ("centre", "heading_rad", "depth_m", "width_m"),
    "paper": None,
    "faults": None,
    "failsafe": None,
}
# and the run options a scenario sets (hil/msg/run.toml), each in its table
for _name, _keys in list(TABLES.items()):
    if _keys is not None:
        TABLES[_name] = tuple(dict.fromkeys(_keys + run_fields.scenario_keys(_name)))
DIVERGENCE = ranges.Range(1e-3, 1e6, unit="m")
NAME_MAX = 128
DOOR_SIZE = ranges.Range(1e-3, 100.0, unit="m")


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
    # the run options (hil/msg/run.toml): the scenario's own, else their defaults
    options: dict = dataclasses.field(default_factory=run_fields.defaults)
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
    keys = TABLES[key]
    if keys is not None:
        for k in value:
            if k not in keys:
                _fail(path, f"{key}.{k}", f"unknown key ({', '.join(keys)})")
    return value


def _numbers(path, key, value, n, rng):
    if not isinstance(value, list) or len(value) != n:
        _fail(path, key, f"must be a list of {n} numbers")
    return tuple(rng.check(f"{path}: {key}[{i}]", v) for i, v in enumerate(value))


def _string(path, key, value) -> str:
    if not isinstance(value, str):
        _fail(path, key, f"must be a string, got {value!r}")
    if "\0" in value:
        _fail(path, key, "must not hold a NUL character")  # no path or LCM string can
    return value


def check_name(where: str, value) -> str:
    """A scenario's or a plant set's name, carried in the run's LCM messages: 1 to NAME_MAX
    printable characters."""
    if not isinstance(value, str) or not 0 < len(value) <= NAME_MAX or not value.isprintable():
        raise InputError(
            f"{where}: must be 1 to {NAME_MAX} printable characters, got {value!r:.80}"
        )
    return value


def _paper(data, path) -> dict:
    """The paper's figures: notes (strings), numbers or lists of numbers, none of them read by a
    run (table5 reads mean_abs_error_robust and _nonrobust)."""
    table = _table(data, path, "paper", required=False)
    for key, value in table.items():
        items = value if isinstance(value, list) else [value]
        if isinstance(value, str):
            continue
        if not items or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
            for v in items
        ):
            _fail(
                path,
                f"paper.{key}",
                f"must be a note, a number or a list of numbers, got {value!r}",
            )
    return table


def _door(data, path) -> Door | None:
    if "door" not in data:
        return None
    d = _table(data, path, "door")
    return Door(
        centre=_numbers(path, "door.centre", d.get("centre"), 2, ranges.POSE["x"]),
        heading_rad=ranges.POSE["theta"].check(f"{path}: door.heading_rad", d.get("heading_rad")),
        depth_m=DOOR_SIZE.check(f"{path}: door.depth_m", d.get("depth_m")),
        width_m=DOOR_SIZE.check(f"{path}: door.width_m", d.get("width_m")),
    )


def _plants(data, path, plants_file) -> dict:
    plants = shared_plants(plants_file)
    for name, table in _table(data, path, "plants", required=False).items():
        check_name(f"{path}: plants", name)
        plants[name] = plant_set(path, f"plants.{name}", table)
    return plants


def load_scenario(path, plants_file: Path = PLANTS_FILE) -> Scenario:
    path = Path(path)
    data = tomlfile.load(path, "scenario file")
    for key in data:
        if key not in TABLES:
            _fail(path, key, f"unknown table ({', '.join(TABLES)})")
    head = _table(data, path, "scenario")
    for key in ("name", "source", "robot"):
        _string(path, f"scenario.{key}", head.get(key))
    check_name(f"{path}: scenario.name", head["name"])
    try:
        robot = robot_file.load_robot(project.named_in(head["robot"], path))
    except InputError as exc:
        _fail(path, "scenario.robot", str(exc))
    p = scenario_path.parse(path, data.get("path"))
    act = _table(data, path, "actuator")
    u_limit = U_LIMIT.check(f"{path}: actuator.u_limit", act.get("u_limit"))
    sensing = _table(data, path, "sensing", required=False)
    sensing = plant_set(path, "sensing", sensing) if sensing else {}
    seed = check_seed(head.get("seed", 1), f"{path}: scenario.seed")
    plants = _plants(data, path, plants_file)
    link = head.get("link", "lcm")
    if link not in LINKS:
        _fail(path, "scenario.link", f"must be one of {', '.join(LINKS)}, got {link!r}")
    default_plant = _string(path, "scenario.default_plant", head.get("default_plant", "changed"))
    if default_plant not in plants:
        _fail(path, "scenario.default_plant", f"unknown plant '{default_plant}'")
    limits = _table(data, path, "limits", required=False)
    divergence = DIVERGENCE.check(
        f"{path}: limits.divergence_error_m", limits.get("divergence_error_m", 3.0)
    )
    faults = parse_faults(path, data.get("faults"))
    check_windows(path, faults, p.duration_s, robot.control_period_s)
    return Scenario(
        path=path,
        name=head["name"],
        source=head["source"],
        robot=robot,
        default_plant=default_plant,
        kind=p.kind,
        t0_s=p.t0_s,
        duration_s=p.duration_s,
        start_pose=p.start_pose,
        u_limit=u_limit,
        seed=seed,
        sensing=sensing,
        plants=plants,
        divergence_error_m=divergence,
        door=_door(data, path),
        waypoints=p.waypoints,
        paper=_paper(data, path),
        link=link,
        options=run_fields.from_scenario(data, path),
        faults=faults,
        failsafe=parse_failsafe(path, data.get("failsafe")),
    )


def design_of(name: str):
    """The robot file of the project's scenario `name` (hil/scenarios/<name>.toml), as (Robot,
    None), or (None, why not): Theorem 1's design of a log whose firmware is not known."""
    if not isinstance(name, str) or not _SCENARIO_NAME.fullmatch(name):
        return None, f"the scenario name {name!r} names no scenario file"
    try:
        return load_scenario(SCENARIOS_DIR / f"{name}.toml").robot, None
    except InputError as exc:
        return None, str(exc)
