"""The true plant's parameters as hil/msg/run.toml declares them ([[plant]]): each one's name in
the plant's --set interface, the range the tools take, where a robot file gives it, and whether a
plant set may give it or a campaign vary it. The plant's own struct and checks are generated from
the same file (scripts/gen_run_fields.py, plant_params.hpp)."""

import dataclasses

from omnitrack import project, tomlfile
from omnitrack.errors import InputError

SCHEMA = project.path("hil", "msg", "run.toml")


@dataclasses.dataclass(frozen=True)
class Param:
    name: str
    type: str  # real | integer | flag | vector3 | seed
    doc: str
    low: float | None = None  # the range the tools take; None: the bench sets it per run
    high: float | None = None
    unit: str = ""
    robot_key: tuple[str, str] | None = None  # (table, key) in a robot file
    robot_check: str = ""  # what the design requires of it there
    settable: bool = False  # a plant set, [sensing] or an override may give it
    vary: bool = False  # a campaign may vary it

    @property
    def integer(self) -> bool:
        return self.type in ("integer", "flag")

    @property
    def width(self) -> int:
        """0 for a scalar, 3 for one value per wheel."""
        return 3 if self.type == "vector3" else 0


def _param(p: dict, where: str) -> Param:
    try:
        rng = p.get("range")
        robot = p.get("robot")
        return Param(
            name=p["name"],
            type=p["type"],
            doc=p["doc"],
            low=rng[0] if rng else None,
            high=rng[1] if rng else None,
            unit=p.get("unit", ""),
            robot_key=tuple(robot["key"].split(".", 1)) if robot else None,
            robot_check=robot["check"] if robot else "",
            settable=bool(p.get("set", False)),
            vary=bool(p.get("vary", False)),
        )
    except (KeyError, IndexError, TypeError, AttributeError) as exc:
        raise InputError(f"{where}: malformed plant parameter ({exc!r})") from None


def _load() -> tuple[Param, ...]:
    doc = tomlfile.load(SCHEMA, "run interface")
    table = doc.get("plant")
    if not isinstance(table, list):
        raise InputError(f"{SCHEMA}: expected [[plant]] tables")
    return tuple(_param(p, f"{SCHEMA}: plant[{i}]") for i, p in enumerate(table))


PARAMS: tuple[Param, ...] = _load()
