"""What the bench runs the controller on: one base class and a registry of targets by name.
`posix` is the firmware as a process on this machine, `standin` the tests' double-precision
stand-in, `qemu` and `serial` the STM32F405 image in QEMU or on a board (hil/mcu_target.py,
imported when asked for).
"""

import abc
import importlib
from pathlib import Path
from typing import ClassVar

from omnitrack import builddir, project
from omnitrack.errors import InputError
from omnitrack.hil.board import Board, beside, read_board


def posix_firmware(variant: str = "posix", root: Path | None = None) -> Path:
    """posix: the LCM build; posix-can: the CAN build; in the build directory, or in the build
    tree `root` (a design's, omnitrack.hil.variants)."""
    return (root or builddir.build_dir()).joinpath("firmware", variant, "omnitrack-fw")


class Target(abc.ABC):
    """A controller speaking the bench protocol (docs/interfaces.md, The firmware process),
    started as `executable JOIN_ARGS`, on a board whose description the plant must match."""

    name: ClassVar[str]

    # the firmware builds this target can run: the transport picks one
    variants: ClassVar[tuple[str, ...]] = ("posix",)
    # the transport a run takes when neither the command line nor the scenario names one
    default_transport: ClassVar[str | None] = None
    # runs on the plant's core (processes.CpuPool): a process that hands control back and forth
    # with the plant every step does; an emulator with threads of its own does better unpinned
    share_core: ClassVar[bool] = True
    # The plant of a build tree whose SIL firmware, at this target's PWM period, replays its
    # runs for the score and the back-to-back check (logs/replay.py, REPLAY_PORTS); a design's
    # build makes it. None: the control is not the firmware's portable core, and the log's own
    # telemetry is scored.
    replay_plant: ClassVar[str | None] = "omnitrack-plant"
    # answers each configuration with what it was built for (firmware/proto/ot_facts.h), which
    # the plant checks against the board and the design before step 0 (--expect-facts)
    reports_facts: ClassVar[bool] = True
    # the most knots of a timing plan it takes (plan_t, CAN's PLAN_*), and why no more
    plan_knots_max: ClassVar[int] = 1024
    plan_knots_why: ClassVar[str] = ""

    def __init__(self, executable: Path | None = None, variant: str = "posix"):
        if variant not in self.variants:
            raise InputError(
                f"target {self.name} does not speak over this transport (it needs {variant})"
            )
        self.given = executable is not None
        self.variant = variant
        self.executable = (
            Path(executable) if executable is not None else self.default_executable(variant)
        )

    @classmethod
    @abc.abstractmethod
    def default_executable(cls, variant: str = "posix") -> Path:
        """The executable when none is given."""

    @classmethod
    def built_executable(cls, root: Path, variant: str = "posix") -> Path | None:
        """The executable that the make of the build tree `root` gives this target, for a
        design's own build (--design); None: no build of this machine's makes it."""
        return None

    @abc.abstractmethod
    def board(self) -> Board:
        """The board description the plant must match (its PWM period)."""

    def check(self) -> None:
        """Refuses a target that cannot start, before anything else does."""
        hint = None if self.given else builddir.MAKE_HINT
        builddir.require_executable(self.executable, "firmware executable", hint)

    def command(self, join_args: list[str]) -> list[str]:
        return [str(self.executable), *join_args]

    def run_args(self, failsafe_args: list[str]) -> list[str]:
        """The firmware's options for one run: the supervisor's settings (the posix build's
        ot_run_options); a target without them takes none."""
        return []

    def check_link(self, link) -> None:  # noqa: B027 (most targets take any variant's link)
        """Refuses, before anything starts, a transport's options this target cannot use."""

    def collect(self) -> dict:
        """What the target can tell of the run once the plant is done, for timing.json."""
        return {}

    def fault(self) -> dict | None:
        """The fault record of a target that took a fault, when it keeps one."""
        return None

    def release(self) -> None:  # noqa: B027 (most targets hold nothing)
        """Lets go of what the target holds for a run."""


class PosixTarget(Target):
    """The posix build of the firmware, or another build of it given as its executable; its
    board description is the board.json beside that executable."""

    name = "posix"
    variants = ("posix", "posix-can")

    @classmethod
    def default_executable(cls, variant: str = "posix") -> Path:
        return posix_firmware(variant)

    @classmethod
    def built_executable(cls, root: Path, variant: str = "posix") -> Path | None:
        return posix_firmware(variant, root)

    def board(self) -> Board:
        return beside(self.executable)

    def run_args(self, failsafe_args: list[str]) -> list[str]:
        return list(failsafe_args)

    def check_link(self, link) -> None:
        if getattr(link, "device", None):
            raise InputError(
                "target posix serves SLCAN itself: --can-channel with slcan is for --target serial"
            )


class StandinTarget(Target):
    """The tests' stand-in firmware, test/hil/standin-fw: the control law in double precision,
    on the posix board's values."""

    name = "standin"
    replay_plant = None  # double precision: no build of the core gives its commands
    reports_facts = False
    plan_knots_max = 0
    plan_knots_why = "the stand-in follows no timing plan"

    @classmethod
    def default_executable(cls, variant: str = "posix") -> Path:
        return project.path("test", "hil", "standin-fw")

    def board(self) -> Board:
        return beside(posix_firmware())


TARGETS: dict[str, type[Target]] = {cls.name: cls for cls in (PosixTarget, StandinTarget)}
# name -> (module, class), imported on first use
LAZY: dict[str, tuple[str, str]] = {
    "qemu": ("omnitrack.hil.mcu_target", "QemuTarget"),
    "serial": ("omnitrack.hil.mcu_target", "SerialTarget"),
}


def register(cls: type[Target]) -> type[Target]:
    """Adds a target class under its name (usable as a decorator)."""
    TARGETS[cls.name] = cls
    return cls


def names() -> list[str]:
    return sorted({*TARGETS, *LAZY})


def lookup(name: str) -> type[Target]:
    if name not in TARGETS and name in LAZY:
        module, cls = LAZY[name]
        TARGETS[name] = getattr(importlib.import_module(module), cls)
    if name not in TARGETS:
        raise InputError(f"unknown target '{name}' (known: {', '.join(names())})")
    return TARGETS[name]


def create(name: str, executable: Path | None = None, variant: str = "posix") -> Target:
    return lookup(name)(executable, variant)


def replay_argv(plant: Path, firmware_options: list[str]) -> list[str]:
    return [str(plant), "--sil", *firmware_options]


# Each replay plant of mk/hil.mk and the SIL port it links, whose board.json gives its period.
REPLAY_PORTS = {
    "omnitrack-plant": "posix-sil",
    "omnitrack-plant-stm32f405-pwm": "posix-sil-stm32f405-pwm",
}


def plant_executable(root: Path | None = None) -> Path:
    """The plant emulator (with the SIL firmware linked in) in the build directory, or in the
    build tree `root` (a design's, omnitrack.hil.variants)."""
    return (root or builddir.build_dir()).joinpath("hil", "omnitrack-plant")


def replay_for(pwm_period: int, firmware_options: list[str], root: Path | None = None) -> list:
    """The argv of the host build that replays a run whose bridges count in `pwm_period`, with
    the run's firmware options: the plant whose SIL firmware has that period, in the build
    directory, or in the build tree `root` (a design's). InputError where none is built."""
    tree = root or builddir.build_dir()
    periods = []
    for plant, port in REPLAY_PORTS.items():
        try:
            period = read_board(tree / "firmware" / port / "board.json").pwm_period_counts
        except InputError:
            continue  # not built
        if period == pwm_period and (tree / "hil" / plant).is_file():
            return replay_argv(tree / "hil" / plant, firmware_options)
        periods.append(str(period))
    raise InputError(
        f"no host build replays a run at PWM period {pwm_period} (built: "
        f"{', '.join(periods) or 'none'}; make builds them, and --no-replay scores the log's "
        f"own telemetry)"
    )


def replay_of(info, root: Path | None = None) -> list[str]:
    """replay_for a logged run: its bench_info_t's PWM period and firmware options."""
    return replay_for(info.pwm_period_counts, info.firmware_options.split(), root)
