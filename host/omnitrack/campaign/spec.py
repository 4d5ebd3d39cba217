"""Campaign files (hil/campaigns/*.toml): base scenarios and controllers, the distributions of
the true plant's parameters and of the start pose, the number of draws and the campaign seed.

Draw i of a campaign takes its values from a generator seeded by (campaign seed, i) alone, so
one file always gives the same runs, and the first N draws are the same whatever `runs` says.
Each draw runs once for every scenario and controller (paired: the controllers meet the same
plants). A run is named by the SHA-256 of its full parameter set, which is what resume keys on.

The scenarios and the design a campaign names are paths taken as omnitrack.project.named_in
says: from the project's directory in the project's own campaign files, from the current
directory in any other.
"""

import dataclasses
import hashlib
import json
import math
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from omnitrack import input_files, project, tomlfile
from omnitrack.design import plant_params, ranges
from omnitrack.design.robot import load_robot
from omnitrack.errors import InputError
from omnitrack.hil.bench import LIMITS_S
from omnitrack.hil.faults import check_windows
from omnitrack.hil.scenario import (
    CONTROLLERS,
    PLANT_ONLY_KEYS,
    SEED_MAX,
    check_overrides,
    load_scenario,
)
from omnitrack.hil.scenario_path import check_duration
from omnitrack.logs import metric_registry
from omnitrack.messages import plan_message, run_fields

# sil: the firmware inside the plant's process; lcm and can: the posix firmware as a process of
# its own; qemu: the STM32F405 image in QEMU, over CAN (SLCAN).
LINKS = ("sil", "lcm", "can", "qemu")
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "choice": ("values",),
}
# The true plant's parameters a campaign may vary, with the range of each (a draw must lie in
# it: omnitrack.design.ranges).
VARIABLE = {p.name: ranges.PLANT[p.name] for p in plant_params.PARAMS if p.vary}
# The start pose's offsets, whose sums with each scenario's start pose are checked too.
POSE_AXES = ("dx_m", "dy_m", "dtheta_rad")
POSE_RANGES = dict(zip(POSE_AXES, ranges.POSE.values()))
# A normal distribution without a clip on one side must keep this many standard deviations
# inside its parameter's range there (beyond 10 std a draw has a chance of about 1e-23).
NORMAL_REACH = 10.0
CAMPAIGN_KEYS = {
    "plans",
    "name",
    "seed",
    "runs",
    "scenarios",
    "controllers",
    "plant",
    "duration_s",
    "link",
    "timeout_s",
    "retries",
    "keep_logs",
    "limits",
    "pass",
    "design",
} | {o.name for o in run_fields.campaign_options()}
RUNS_MAX = 1_000_000
# The metrics a campaign may state a limit on (campaign.limits): the summary counts the runs
# within every one of them.
LIMIT_METRICS = metric_registry.limit_columns()


@dataclasses.dataclass(frozen=True)
class Dist:
    kind: str
    args: dict
    width: int  # 0: a scalar; 3: one draw per wheel

    def draw(self, rng: np.random.Generator, within: ranges.Range):
        n = self.width or 1
        if self.kind == "uniform":
            values = rng.uniform(self.args["low"], self.args["high"], n)
        elif self.kind == "normal":
            values = rng.normal(self.args["mean"], self.args["std"], n)
            values = np.clip(values, self.args.get("low", -np.inf), self.args.get("high", np.inf))
        else:
            pick = self.args["values"][int(rng.integers(len(self.args["values"])))]
            return list(pick) if isinstance(pick, list) else float(pick)
        # the range holds every draw but a normal's beyond NORMAL_REACH std
        values = np.clip(values, within.low, within.high)
        return [float(v) for v in values] if self.width else float(values[0])


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: all that decides its outcome, and its identity."""

    index: int  # the draw
    scenario: str  # the scenario file, as the campaign names it
    scenario_sha256: str
    controller: str
    plant: str
    duration_s: float | None
    link: str
    seed: int
    overrides: dict
    start_pose: list | None  # None: the scenario's
    design: str | None = None  # the robot file whose gains the firmware has; None: the build's
    design_sha256: str | None = None
    # the run options the campaign sets (hil/msg/run.toml); one it does not: the scenario's
    options: dict = dataclasses.field(default_factory=dict)
    plan: str | None = None  # a timing plan's plan.json for the scenario (hil run --plan)
    plan_crc32: int | None = None  # its timing table's CRC: part of the run's identity

    def params(self) -> dict:
        params = {
            "scenario": self.scenario,
            "scenario_sha256": self.scenario_sha256,
            "controller": self.controller,
            "plant": self.plant,
            "duration_s": self.duration_s,
            "link": self.link,
            "seed": self.seed,
            "overrides": self.overrides,
            "start_pose": self.start_pose,
        }
        # only with a design, so that the runs of the build's own firmware keep their names
        if self.design is not None:
            params["design"] = self.design
            params["design_sha256"] = self.design_sha256
        # only those the campaign sets, for the same reason
        params.update(self.options)
        if self.plan is not None:
            params["plan"] = self.plan
            params["plan_crc32"] = self.plan_crc32
        return params

    @property
    def run_id(self) -> str:
        text = json.dumps(self.params(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class Campaign:
    path: Path
    name: str
    seed: int
    runs: int
    scenarios: tuple
    controllers: tuple
    plant: str | None
    duration_s: float | None
    link: str
    timeout_s: float | None
    retries: int
    keep_logs: bool
    limits: dict  # {metric: the largest value a run may have}
    must_pass: dict  # {controller: the least fraction of its runs ok}: [campaign.pass]
    vary: dict  # {key: Dist}
    pose: dict  # {axis: Dist}
    design: str | None = None  # a robot file: the firmware built with its gains (--design)
    options: dict = dataclasses.field(default_factory=dict)  # run options for every run
    plans: dict = dataclasses.field(default_factory=dict)  # scenario file -> plan.json

    def with_design(self, design: str | None) -> "Campaign":
        """The campaign with another design (`campaign run --design`)."""
        if design is None:
            return self
        load_robot(design)
        return dataclasses.replace(self, design=str(design))

    @property
    def design_sha256(self) -> str | None:
        if self.design is None:
            return None
        return hashlib.sha256(input_files.read_bytes(self.design, "robot file")).hexdigest()

    def expand(self, draws: int | None = None) -> list[RunSpec]:
        """The runs of the first `draws` draws (all of them by default), in a fixed order."""
        n = self.runs if draws is None else min(draws, self.runs)
        loaded = {s: load_scenario(s) for s in self.scenarios}
        shas = {
            s: hashlib.sha256(input_files.read_bytes(s, "scenario file")).hexdigest()
            for s in self.scenarios
        }
        design_sha = self.design_sha256
        out = []
        for i in range(n):
            rng = np.random.default_rng(np.random.SeedSequence([self.seed, i]))
            seed = int(rng.integers(0, SEED_MAX + 1))
            overrides = {k: d.draw(rng, VARIABLE[k]) for k, d in sorted(self.vary.items())}
            delta = [
                self.pose[a].draw(rng, POSE_RANGES[a]) if a in self.pose else 0.0 for a in POSE_AXES
            ]
            for s in self.scenarios:
                sc = loaded[s]
                pose = [p + d for p, d in zip(sc.start_pose, delta)] if self.pose else None
                if pose is not None:
                    # a scenario's pose plus an offset can leave the range each is within
                    ranges.check_pose(f"{self.path}: start_pose of draw {i} on {s}", pose)
                for c in self.controllers:
                    out.append(
                        RunSpec(
                            index=i,
                            scenario=s,
                            scenario_sha256=shas[s],
                            controller=c,
                            plant=self.plant or sc.default_plant,
                            duration_s=self.duration_s,
                            link=self.link,
                            seed=seed,
                            overrides=overrides,
                            start_pose=pose,
                            design=self.design,
                            design_sha256=design_sha,
                            options=dict(self.options),
                            plan=None if s not in self.plans else str(self.plans[s].path),
                            plan_crc32=None if s not in self.plans else self.plans[s].crc32,
                        )
                    )
        return out


def _fail(path, key, why) -> NoReturn:
    raise InputError(f"{path}: {key}: {why}")


def _num(path, key, value, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(path, key, f"must be a finite number, got {value!r}")
    if positive and value <= 0:
        _fail(path, key, f"must be > 0, got {value}")
    return float(value)


def _named_numbers(path, key, table, names, what: str, name_is: str) -> dict:
    """A table of `key` whose names are among `names` and whose values are finite numbers."""
    if not isinstance(table, dict):
        _fail(path, key, f"must be a table of {what}")
    out = {}
    for name, value in table.items():
        if name not in names:
            _fail(path, f"{key}.{name}", f"not {name_is} ({', '.join(names)})")
        out[name] = _num(path, f"{key}.{name}", value)
    return out


def _must_pass(path, table, controllers) -> dict:
    """[campaign.pass]: controller = the least fraction of its runs that must be ok for the
    campaign to pass; a controller it leaves out is a reference, reported and not judged. With
    no table, every run of every controller must be ok."""
    if table is None:
        return {c: 1.0 for c in controllers}
    what = "controller = least fraction of runs ok"
    if table == {}:
        _fail(path, "campaign.pass", f"must be a table of {what}")
    out = _named_numbers(
        path, "campaign.pass", table, controllers, what, "a controller of the campaign"
    )
    for key, fraction in out.items():
        if not 0.0 < fraction <= 1.0:
            _fail(path, f"campaign.pass.{key}", f"must be a fraction in (0, 1], got {table[key]!r}")
    return out


def _int(path, key, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        _fail(path, key, f"must be an integer in {lo}..{hi}, got {value!r}")
    return value


def _within(path, key, value, within: ranges.Range) -> float:
    if not within.low <= value <= within.high:
        _fail(path, key, f"must lie in {within.text()}, the parameter's range, got {value!r}")
    return value


def _dist(path, where, table, width, within: ranges.Range):
    if not isinstance(table, dict):
        _fail(path, where, "must be a table with dist = uniform, normal or choice")
    kind = table.get("dist")
    if kind not in DISTRIBUTIONS:
        _fail(path, f"{where}.dist", f"must be one of {', '.join(DISTRIBUTIONS)}, got {kind!r}")
    allowed = set(DISTRIBUTIONS[kind]) | {"dist"} | ({"low", "high"} if kind == "normal" else set())
    for key in table:
        if key not in allowed:
            _fail(path, f"{where}.{key}", f"not a field of a {kind} distribution")
    for key in DISTRIBUTIONS[kind]:
        if key not in table:
            _fail(path, f"{where}.{key}", f"missing (a {kind} distribution needs it)")
    args: dict[str, Any] = {}
    if kind == "choice":
        values = table["values"]
        if not isinstance(values, list) or not values:
            _fail(path, f"{where}.values", "must be a non-empty list")
        for v in values:
            if width:
                if not isinstance(v, list) or len(v) != width:
                    _fail(path, f"{where}.values", f"each value must be a list of {width} numbers")
                nums = [_num(path, f"{where}.values", x) for x in v]
            else:
                nums = [_num(path, f"{where}.values", v)]
            for x in nums:
                _within(path, f"{where}.values", x, within)
        args["values"] = values
        return Dist(kind, args, width)
    for key in table:
        if key != "dist":
            args[key] = _num(path, f"{where}.{key}", table[key])
    if kind == "uniform":
        low, high = args["low"], args["high"]
        if not low < high:
            _fail(path, f"{where}", f"low must be below high, got {low} and {high}")
        if not math.isfinite(high - low):
            # numpy's uniform draw overflows on it
            _fail(path, where, f"the width high - low must be finite, got {low} to {high}")
        if low < within.low:
            _fail(path, f"{where}.low", f"must be at least {within.low:g}, got {low}")
        _within(path, f"{where}.high", high, within)
        return Dist(kind, args, width)
    mean, std = args["mean"], args["std"]
    if std <= 0:
        _fail(path, f"{where}.std", f"must be > 0, got {std}")
    _within(path, f"{where}.mean", mean, within)
    if "low" in args and "high" in args and not args["low"] < args["high"]:
        _fail(path, where, "low must be below high")
    # a least value of 0 or more is a physical one (no negative mass): the clip is stated
    if within.low >= 0 and args.get("low", -math.inf) < within.low:
        _fail(
            path,
            f"{where}.low",
            f"must be given and at least {within.low:g}: a normal draw can fall below it",
        )
    # each clip that is not given: the draw's reach on that side must stay in the range
    for side, sign, bound, beyond in (
        ("low", -1, within.low, "below"),
        ("high", 1, within.high, "above"),
    ):
        if side in args:
            _within(path, f"{where}.{side}", args[side], within)
        elif not sign * (mean + sign * NORMAL_REACH * std) <= sign * bound:
            _fail(
                path,
                f"{where}.{side}",
                f"must be given: mean {'-+'[sign > 0]} {NORMAL_REACH:g} std is {beyond} the range "
                f"{within.text()}",
            )
    return Dist(kind, args, width)


def _plans(path, table, scenarios, loaded) -> dict:
    """[campaign.plans]: scenario file = an `omnitrack path plan` folder or plan.json, each
    checked to be a whole plan for that scenario's path."""
    if not isinstance(table, dict):
        _fail(path, "campaign.plans", "must be a table of scenario file = plan folder")
    by_file = dict(zip(scenarios, loaded, strict=True))
    plans = {}
    for name, where in table.items():
        s = project.named_in(name, path)
        if s not in by_file:
            _fail(path, f"campaign.plans.{name}", "not one of campaign.scenarios")
        if not isinstance(where, str) or not where:
            _fail(path, f"campaign.plans.{name}", "must be a plan folder")
        try:
            plan = plan_message.load_plan(project.named_in(where, path))
            plan_message.check_for(plan, by_file[s])
        except InputError as exc:
            _fail(path, f"campaign.plans.{name}", str(exc))
        plans[s] = plan
    return plans


def check_design(path, key: str, design) -> str:
    """A design must be a robot file that loads; its gains are checked when it is built."""
    if not isinstance(design, str) or not design or "\0" in design:
        _fail(path, key, f"must be a robot file's path, got {design!r}")
    design = project.named_in(design, path)
    try:
        load_robot(design)
    except InputError as exc:
        _fail(path, key, str(exc))
    return design


def load_campaign(path) -> Campaign:
    path = Path(path)
    data = tomlfile.load(path, "campaign file")
    for key in data:
        if key not in ("campaign", "vary", "start_pose"):
            _fail(path, key, "unknown table (campaign, vary, start_pose)")
    head = data.get("campaign")
    if not isinstance(head, dict):
        _fail(path, "campaign", "missing table")
    for key in head:
        if key not in CAMPAIGN_KEYS:
            _fail(path, f"campaign.{key}", "unknown field")
    name = head.get("name")
    if not isinstance(name, str) or not name:
        _fail(path, "campaign.name", "must be a non-empty string")
    if "seed" not in head:
        _fail(path, "campaign.seed", "missing")
    seed = _int(path, "campaign.seed", head["seed"], 0, 2**63 - 1)
    runs = _int(path, "campaign.runs", head.get("runs"), 1, RUNS_MAX)
    scenarios = head.get("scenarios")
    if (
        not isinstance(scenarios, list)
        or not scenarios
        or not all(isinstance(s, str) and s and "\0" not in s for s in scenarios)
    ):
        _fail(path, "campaign.scenarios", "must be a non-empty list of scenario files")
    if len(set(scenarios)) != len(scenarios):
        _fail(path, "campaign.scenarios", "a scenario is named twice")
    scenarios = [project.named_in(s, path) for s in scenarios]
    loaded = []
    for s in scenarios:
        try:
            loaded.append(load_scenario(s))
        except InputError as exc:
            _fail(path, "campaign.scenarios", str(exc))
    controllers = head.get("controllers", list(CONTROLLERS))
    if (
        not isinstance(controllers, list)
        or not controllers
        or any(c not in CONTROLLERS for c in controllers)
        or len(set(controllers)) != len(controllers)
    ):
        _fail(
            path,
            "campaign.controllers",
            f"must list distinct controllers of {', '.join(CONTROLLERS)}, got {controllers!r}",
        )
    plant = head.get("plant")
    if plant is not None:
        if not isinstance(plant, str):
            _fail(path, "campaign.plant", "must be a plant set's name")
        for sc in loaded:
            try:
                sc.check_plant(plant)
            except InputError as exc:
                _fail(path, "campaign.plant", str(exc))
    duration = head.get("duration_s")
    if duration is not None:
        duration = check_duration(f"{path}: campaign.duration_s", duration)
        for sc in loaded:
            try:
                check_windows(sc.path, sc.faults, duration, sc.robot.control_period_s)
            except InputError as exc:
                _fail(path, "campaign.duration_s", str(exc))
    timeout = head.get("timeout_s")
    if timeout is not None:
        timeout = _num(path, "campaign.timeout_s", timeout, positive=True)
        if timeout > LIMITS_S["timeout_s"]:
            _fail(path, "campaign.timeout_s", f"must be at most {LIMITS_S['timeout_s']:g} s")
    link = head.get("link", "sil")
    if link not in LINKS:
        _fail(path, "campaign.link", f"must be one of {', '.join(LINKS)}, got {link!r}")
    retries = _int(path, "campaign.retries", head.get("retries", 2), 0, 100)
    keep_logs = head.get("keep_logs", False)
    if not isinstance(keep_logs, bool):
        _fail(path, "campaign.keep_logs", f"must be true or false, got {keep_logs!r}")
    design = head.get("design")
    if design is not None:
        design = check_design(path, "campaign.design", design)
    options = run_fields.check(
        {o.name: head[o.name] for o in run_fields.campaign_options() if o.name in head},
        f"{path}: campaign",
        run_fields.campaign_options(),
    )
    limits = _named_numbers(
        path,
        "campaign.limits",
        head.get("limits", {}),
        LIMIT_METRICS,
        "metric = largest value",
        "a metric with a limit",
    )
    must_pass = _must_pass(path, head.get("pass"), controllers)
    plans = _plans(path, head.get("plans", {}), scenarios, loaded)

    vary_table = data.get("vary", {})
    if not isinstance(vary_table, dict):
        _fail(path, "vary", "must be a table of parameters")
    vary = {}
    for key, table in vary_table.items():
        if key not in VARIABLE:
            _fail(path, f"vary.{key}", f"not a parameter to vary ({', '.join(VARIABLE)})")
        vary[key] = _dist(path, f"vary.{key}", table, PLANT_ONLY_KEYS.get(key, 0), VARIABLE[key])
    pose_table = data.get("start_pose", {})
    if not isinstance(pose_table, dict):
        _fail(path, "start_pose", "must be a table of dx_m, dy_m, dtheta_rad")
    pose = {}
    for key, table in pose_table.items():
        if key not in POSE_AXES:
            _fail(path, f"start_pose.{key}", f"unknown axis ({', '.join(POSE_AXES)})")
        pose[key] = _dist(path, f"start_pose.{key}", table, 0, POSE_RANGES[key])
    campaign = Campaign(
        path=path,
        name=name,
        seed=seed,
        runs=runs,
        scenarios=tuple(scenarios),
        controllers=tuple(controllers),
        plant=plant,
        duration_s=duration,
        link=link,
        timeout_s=timeout,
        retries=retries,
        keep_logs=keep_logs,
        limits=limits,
        must_pass=must_pass,
        vary=vary,
        pose=pose,
        design=design,
        options=options,
        plans=plans,
    )
    # the bench's own check of the first draw's values: a key it refuses is refused here
    for run in campaign.expand(1):
        try:
            check_overrides(dict(run.overrides))
        except InputError as exc:
            _fail(path, "vary", str(exc))
    return campaign
