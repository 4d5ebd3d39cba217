"""Plant sets (hil/plants.toml, a scenario's [plants.NAME] and [sensing]) and a run's plant
overrides: the true plant's parameters by their names in the plant's --set interface, each
within its physical range (omnitrack.design.ranges), so that the plant never refuses one."""

from omnitrack import project, tomlfile
from omnitrack.design import plant_params, ranges
from omnitrack.errors import InputError

PLANTS_FILE = project.path("hil", "plants.toml")

# Plant parameters taken from the robot file (same names in the plant's --set interface), and
# those a plant set or [sensing] may give besides, with their width (0: a scalar, 3: one value
# per wheel): hil/msg/run.toml's [[plant]].
ROBOT_KEYS = tuple(p.name for p in plant_params.PARAMS if p.robot_key is not None)
PLANT_ONLY_KEYS = {p.name: p.width for p in plant_params.PARAMS if p.settable}


def _fail(where, why):
    raise InputError(f"{where}: {why}")


def value(where: str, key: str, raw):
    """One parameter's value, a number or a list of one per wheel, within its range."""
    rng = ranges.PLANT[key]
    width = PLANT_ONLY_KEYS.get(key, 0)
    if not width:
        return rng.check(where, raw)
    if not isinstance(raw, list) or len(raw) != width:
        _fail(where, f"must be a list of {width} numbers, got {raw!r}")
    return [rng.check(f"{where}[{i}]", v) for i, v in enumerate(raw)]


def plant_values(path, prefix: str, table: dict) -> dict:
    """A table of parameters; `path` and `prefix` name them in errors."""
    out = {}
    head = f"{path}: " if path else ""
    for key, raw in table.items():
        where = f"{head}{prefix}{key}"
        if key not in PLANT_ONLY_KEYS and key not in ROBOT_KEYS:
            _fail(where, "unknown plant parameter")
        out[key] = value(where, key, raw)
    return out


def plant_set(path, name: str, table) -> dict:
    if not isinstance(table, dict):
        _fail(f"{path}: {name}", "must be a table of plant parameters")
    return plant_values(path, f"{name}.", table)


def check_overrides(overrides) -> dict:
    """A run's plant overrides {key: number or list}, checked as a plant set's keys are."""
    if not isinstance(overrides, dict):
        raise InputError(f"plant overrides must be a mapping of keys to values, got {overrides!r}")
    return plant_values("plant override", "", overrides)


def shared_plants(plants_file=PLANTS_FILE) -> dict:
    data = tomlfile.load(plants_file, "plant-set file")
    return {name: plant_set(plants_file, name, table) for name, table in data.items()}
