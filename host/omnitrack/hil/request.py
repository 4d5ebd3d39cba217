"""What a bench run is asked to do, and what it gives back."""

import dataclasses
import enum
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omnitrack.hil.scenario import Scenario
from omnitrack.messages import run_fields


@dataclasses.dataclass(frozen=True)
class Request:
    """One run: the scenario, the controller and the true plant, and where and on what it runs.
    The seed and the plant overrides are the run's own; the scenario is left as loaded."""

    scenario: Scenario
    controller: str
    plant: str
    out_dir: Path
    duration_s: float | None = None  # None: the scenario's
    seed: int | None = None  # None: the scenario's
    plant_overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    target: str = "posix"
    firmware: Path | None = None  # the target's executable; None: the target's own
    # the plant emulator, whose SIL build runs the firmware in --link sil; None: the build's
    plant_executable: Path | None = None
    # the design the executables were built with (omnitrack.hil.compiled.record), checked
    # against what they carry; None: metrics.json names the one the executable carries
    design: Mapping[str, Any] | None = None
    transport: str = "lcm"
    transport_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    realtime: bool = False  # the same as pace=1
    pace: int = 0  # N times real time; 0: as fast as lock-step goes
    session: int | None = None  # the run's identifier; None: drawn at random
    timeout_s: float | None = None  # None: 60 s plus three times the simulated time
    step_timeout_s: float = 5.0
    # the run's own run options (hil/msg/run.toml), by name; one not named is the scenario's
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    plot: bool = True
    # a timing plan (omnitrack path plan's folder or plan.json): the firmware follows its rates
    plan: Path | None = None
    keep_log: bool = True  # False: run.lcmlog is removed once scored (and plotted)

    @property
    def run_options(self) -> dict[str, Any]:
        """Every run option's value for this run."""
        return run_fields.resolve(self.scenario.options, self.options)

    @property
    def label(self) -> str:
        return f"{self.scenario.name} {self.controller}/{self.plant}"


class Status(enum.Enum):
    OK = "ok"
    FAILED = "failed"


@dataclasses.dataclass(frozen=True)
class Result:
    status: Status
    label: str
    out_dir: Path
    message: str | None = None  # the one-line cause of a failed run
    metrics: dict | None = None  # None when the run ended before its log could be scored
    timing: dict | None = None
    cpu: int | None = None  # the core the run's plant and target were pinned to

    @property
    def ok(self) -> bool:
        return self.status is Status.OK


@dataclasses.dataclass(frozen=True)
class Progress:
    """Sent to the caller's callback as the plant steps: step of steps done."""

    label: str
    step: int
    steps: int
