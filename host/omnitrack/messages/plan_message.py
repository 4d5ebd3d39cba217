"""plan_t of a timing plan (hil/msg/plan_t.lcm): the timing table of an `omnitrack path plan`
folder's plan.json, checked against what the firmware holds (protocol PLAN_*) and against the
scenario it is run with."""

import dataclasses
import math
import zlib
from pathlib import Path

from omnitrack import input_files
from omnitrack.errors import InputError
from omnitrack.messages import protocol

PLAN_FILE = "plan.json"
MAX_BYTES = 4 * 2**20


@dataclasses.dataclass(frozen=True)
class Plan:
    path: Path
    scenario_kind: str
    nominal_duration_s: float
    duration_s: float
    knot_us: int
    rates_q14: tuple

    @property
    def crc32(self) -> int:
        return zlib.crc32(b"".join(r.to_bytes(2, "little") for r in self.rates_q14))


def _fail(path, why):
    raise InputError(f"{path}: {why}")


def load_plan(where) -> Plan:
    """The plan of a folder (its plan.json) or of a plan.json named directly."""
    path = Path(where)
    if path.is_dir():
        path = path / PLAN_FILE
    data = input_files.read_json(path, "plan", MAX_BYTES)
    if not isinstance(data, dict):
        _fail(path, "must be a JSON object (omnitrack path plan writes it)")
    table = data.get("timing_table")
    if not isinstance(table, dict):
        _fail(path, "timing_table: missing, or not an object")
    knot, rates, crc = table.get("knot_us"), table.get("rates_q14"), table.get("crc32")
    if not (isinstance(knot, int) and not isinstance(knot, bool)):
        _fail(path, f"timing_table.knot_us: an integer, got {knot!r}")
    if not protocol.PLAN_MIN_KNOT_US <= knot <= protocol.PLAN_MAX_KNOT_US:
        _fail(
            path,
            f"timing_table.knot_us: {protocol.PLAN_MIN_KNOT_US}..{protocol.PLAN_MAX_KNOT_US} us, "
            f"got {knot}",
        )
    if not isinstance(rates, list) or not 2 <= len(rates) <= protocol.PLAN_MAX_KNOTS:
        _fail(path, f"timing_table.rates_q14: a list of 2..{protocol.PLAN_MAX_KNOTS} rates")
    for k, r in enumerate(rates):
        if isinstance(r, bool) or not isinstance(r, int) or not 0 <= r <= protocol.PLAN_RATE_ONE:
            _fail(
                path,
                f"timing_table.rates_q14[{k}]: an integer 0..{protocol.PLAN_RATE_ONE}, got {r!r}",
            )
    kind, nominal, duration = (
        data.get("path"),
        data.get("nominal_duration_s"),
        data.get("duration_s"),
    )
    if not isinstance(kind, str):
        _fail(path, "path: the kind of path it was planned for")
    for name, v in (("nominal_duration_s", nominal), ("duration_s", duration)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            _fail(path, f"{name}: a duration > 0, got {v!r}")
    plan = Plan(path, kind, float(nominal), float(duration), knot, tuple(rates))
    if crc != plan.crc32:
        _fail(path, f"timing_table.crc32: {crc!r}, but the rates' CRC-32 is {plan.crc32}")
    return plan


def check_for(plan: Plan, scenario) -> None:
    """Refuses a plan made for another path than the scenario's."""
    if (
        plan.scenario_kind != scenario.kind
        or abs(plan.nominal_duration_s - scenario.duration_s) > 1e-6
    ):
        raise InputError(
            f"{plan.path}: planned for a {plan.scenario_kind} path of "
            f"{plan.nominal_duration_s:g} s, not {scenario.path}'s {scenario.kind} of "
            f"{scenario.duration_s:g} s"
        )


def plan_message(types, plan: Plan):
    m = types.plan_t()
    m.knot_us = plan.knot_us
    m.n_knots = len(plan.rates_q14)
    m.rate_q14 = list(plan.rates_q14)
    m.crc32 = plan.crc32
    return m
