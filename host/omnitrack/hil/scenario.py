"""Scenario files (hil/scenarios/*.toml): the path, its limits, and the true plant of a run.

A run's true parameters are the robot file's values, overridden by the chosen plant set
(hil/plants.toml, or [plants.NAME] in the scenario), then by the scenario's [sensing].
"""

import dataclasses
import math
import tomllib
from pathlib import Path

from omnitrack import robot as robot_file
from omnitrack.errors import UserError
from omnitrack.hil.paths import REPO

PLANTS_FILE = REPO / "hil" / "plants.toml"
TRAJECTORY_CODES = {"rose": 0, "astroid": 1, "circle": 2, "waypoints": 3}
CONTROLLERS = ("robust", "nonrobust")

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
    "pwm_period_counts",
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


@dataclasses.dataclass
class Door:
    centre: tuple
    heading_rad: float
    depth_m: float
    width_m: float


@dataclasses.dataclass
class Scenario:
    path: Path
    name: str
    source: str
    robot: object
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

    @property
    def trajectory_code(self) -> int:
        return TRAJECTORY_CODES[self.kind]

    def steps(self, duration_s=None) -> int:
        duration = self.duration_s if duration_s is None else duration_s
        return max(1, int(round(duration / self.robot.control_period_s)))

    def plant_params(self, plant: str) -> dict:
        """The full set of true parameters for the plant set `plant`, as plant --set values."""
        if plant not in self.plants:
            raise UserError(
                f"{self.path}: unknown plant '{plant}' (known: {', '.join(sorted(self.plants))})"
            )
        params = {key: getattr(self.robot, key) for key in ROBOT_KEYS}
        params.update(self.plants[plant])
        params.update(self.sensing)
        params["x0"] = list(self.start_pose)
        params["u_limit"] = self.u_limit
        params["seed"] = self.seed
        return params


def _fail(path, key, why):
    raise UserError(f"{path}: {key}: {why}")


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
    out = {}
    for key, value in table.items():
        where = f"plants.{name}.{key}"
        if key in PLANT_ONLY_KEYS and PLANT_ONLY_KEYS[key]:
            out[key] = list(_numbers(path, where, value, PLANT_ONLY_KEYS[key]))
        elif key in PLANT_ONLY_KEYS or key in ROBOT_KEYS:
            out[key] = _number(path, where, value)
        else:
            _fail(path, where, "unknown plant parameter")
    return out


def _load_toml(path: Path) -> dict:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: not valid TOML: {exc}") from None


def shared_plants() -> dict:
    data = _load_toml(PLANTS_FILE)
    return {name: _plant_set(PLANTS_FILE, name, table) for name, table in data.items()}


def load_scenario(path) -> Scenario:
    path = Path(path)
    data = _load_toml(path)
    head = _table(data, path, "scenario")
    for key in ("name", "source", "robot"):
        if not isinstance(head.get(key), str):
            _fail(path, f"scenario.{key}", "must be a string")
    robot_path = Path(head["robot"])
    robot = robot_file.load_robot(robot_path if robot_path.is_absolute() else REPO / robot_path)

    p = _table(data, path, "path")
    kind = p.get("kind")
    if kind not in TRAJECTORY_CODES:
        _fail(path, "path.kind", f"must be one of {', '.join(TRAJECTORY_CODES)}, got {kind!r}")
    duration = _number(path, "path.duration_s", p.get("duration_s"), positive=True)
    t0 = _number(path, "path.t0_s", p.get("t0_s", duration), positive=True)
    start = _numbers(path, "path.start_pose", p.get("start_pose"), 3)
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

    sensing = _table(data, path, "sensing", required=False)
    sensing = _plant_set(path, "sensing", sensing) if sensing else {}
    seed = head.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        _fail(path, "scenario.seed", "must be a non-negative integer")

    plants = shared_plants()
    for name, table in _table(data, path, "plants", required=False).items():
        plants[name] = _plant_set(path, name, table)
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
    )
