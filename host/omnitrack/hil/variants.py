"""The firmware built with another robot file's gains (`--design ROBOT.toml`).

Each design has a build tree of its own, BUILD/variants/<robot file's stem>-<its SHA-256, 12
digits>/, as mk/strong.mk gives the labelled strong design: the gains header, generated into
gains/ there as `omnitrack gains build` would write it and rewritten only when its bytes change,
and the executables a run needs, compiled by one `make` of the same sources with that header.
Stale is what make's dependency check says after the header's regeneration. The generated
messages and constants stay the main build's, and so do the plant's objects but sil.o (the
plant's physics does not depend on the gains): make is told they are up to date (-o), so a
variant never remakes them, and a change of any of them rebuilds the variant whole. A lock on
the variant's folder makes concurrent requests for one design build it once; the build's output
goes to build.log there.
"""

import contextlib
import dataclasses
import fcntl
import hashlib
import os
import re
import shlex
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from omnitrack import builddir, project
from omnitrack.atomic_files import make_dir, write_text_atomic
from omnitrack.errors import InputError, RunError
from omnitrack.hil import compiled, target, transport
from omnitrack.hil.target import plant_executable

if TYPE_CHECKING:  # the design's modules load only where a variant is prepared (the log tools
    # locate one, which needs none of them)
    from omnitrack.design.robot import Robot

VARIANTS_DIR = "variants"
HEADER = "design_gains.h"
LOG = "build.log"
# The main build's generated files that a variant's make must take as they are.
# Every file make generates under the main build's gen/ and lcm/: one left out would be remade
# there by a variant's make (-B rebuilds what it may), and the main build then seen as stale.
GENERATED = (
    ("lcm", ".stamp"),
    ("gen", "include", "ot_protocol.h"),
    ("gen", "include", "ot_run_fields.h"),
    ("gen", "include", "plant_params.hpp"),
    ("gen", "msg", "run_control_t.lcm"),
    ("gen", "msg", "bench_info_t.lcm"),
    ("gen", "msg", "omnitrack.dbc"),
    ("gen", "include", "ot_lcm_check.h"),
    ("gen", "python", "omnitrack_protocol.py"),
    ("gen", "can", "ot_can.c"),
    ("gen", "can", "ot_can.h"),
    ("gen", "can", "omnitrack.dbc"),
    ("gen", "can-table", "ot_can_table.c"),
)
# make splits words on blanks, reads $, %, :, ;, = and # itself: a path must have none of them.
_MAKE_SAFE = re.compile(r"[A-Za-z0-9._/+@,-]+")
_MAKE_ENV = ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEFILES", "MAKEOVERRIDES", "GNUMAKEFLAGS")


@dataclasses.dataclass(frozen=True)
class Variant:
    """A design's build: what a run's Request takes from it."""

    robot_file: str  # as given
    sha256: str  # of the robot file's bytes
    directory: Path
    firmware: Path | None  # the target's executable; None: SIL, the plant runs it
    plant: Path | None  # the plant with the design's SIL firmware (SIL, and every run's replay)
    robot: "Robot | None" = None  # loaded when the variant was prepared
    warning: str | None = None  # the design's sampling warning (omnitrack gains build's)

    @property
    def record(self) -> dict:
        return compiled.record(self.robot_file, self.sha256)

    @property
    def log(self) -> Path:
        return self.directory / LOG

    def check_scenario(self, scenario) -> None:
        """The plant takes its period and encoder from the scenario's robot file, the firmware
        from the design's: they must agree."""
        if self.robot is None:
            return
        for key in ("control_period_s", "encoder_counts_per_rev"):
            mine, theirs = getattr(self.robot, key), getattr(scenario.robot, key)
            if mine != theirs:
                raise InputError(
                    f"{self.robot_file}: {key} = {mine!r}, but the scenario {scenario.path} runs "
                    f"its robot {scenario.robot.path} at {theirs!r}"
                )


def directory(robot_file: str, sha256: str) -> Path:
    stem = re.sub(r"[^A-Za-z0-9_-]", "_", Path(robot_file).stem)[:48] or "robot"
    return builddir.path(VARIANTS_DIR, f"{stem}-{sha256[:12]}")


def _artefacts(root: Path, target_name: str, link: str) -> tuple[Path | None, Path]:
    """(firmware, plant) that a run of `target_name` over `link` takes from the build tree: the
    plant is the tree's for every link, since its SIL firmware, built with the design's gains,
    replays the run (logs/replay.py)."""
    backend = transport.backend(link)
    if backend.in_process_target:
        if target_name != "posix":
            raise InputError(f"transport {link} runs the posix firmware inside the plant")
        return None, plant_executable(root)
    exe = target.lookup(target_name).built_executable(root, backend.firmware_variant)
    if exe is None:
        built = [n for n in target.names() if target.lookup(n).built_executable(root)]
        raise InputError(
            f"--design builds the firmware of --target {' or '.join(built)}, "
            f"not of --target {target_name}"
        )
    return exe, plant_executable(root)


def _replay_plant(plant: Path, target_name: str) -> list[Path]:
    """The tree's plant that replays the runs of `target_name` (at its board's PWM period), if
    not `plant` itself."""
    name = target.lookup(target_name).replay_plant
    return [] if name is None or name == plant.name else [plant.with_name(name)]


def locate(robot_file: str, sha256: str, target_name: str, link: str) -> Variant:
    """The variant of a design that was prepared before (a campaign's run): nothing is built,
    the bench checks that the executable carries `sha256`."""
    vdir = directory(robot_file, sha256)
    firmware, plant = _artefacts(vdir, target_name, link)
    return Variant(robot_file, sha256, vdir, firmware, plant)


def source_root() -> Path:
    """The checkout the package runs from, whose Makefile builds the variants."""
    root = project.checkout()
    if root is None or not (root / "mk" / "firmware.mk").is_file():
        raise InputError(
            "a design's firmware is built with the project's Makefile, which an installed "
            "omnitrack has not: run this from a checkout of the project"
        )
    return root


def _make_safe(path: Path, what: str) -> str:
    text = str(path)
    if not _MAKE_SAFE.fullmatch(text):
        raise InputError(
            f"{what} {text}: make cannot take this path (use letters, digits and ._/+@,- only)"
        )
    return text


def _shared_plant_objects(main: Path) -> list[Path]:
    """The main build's plant objects that a variant links as they are: all but sil.o, which
    is compiled with the design's header (mk/hil.mk)."""
    return sorted(p for p in (main / "hil" / "obj").glob("*.o") if p.name != "sil.o")


def _generated_digest() -> str:
    """The SHA-256 of the main build's files that a variant takes as they are: the generated
    files its objects include, and the plant objects it links."""
    h = hashlib.sha256()
    main = builddir.build_dir()
    files = [main.joinpath(*parts) for parts in GENERATED]
    # lcm-gen's output: the stamp says when, not what
    files += sorted(p for p in (main / "lcm" / "c").rglob("*") if p.is_file())
    files += _shared_plant_objects(main)
    for path in files:
        h.update(str(path.relative_to(main)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def _make_argv(root: Path, vdir: Path, goals: list[Path]) -> list[str]:
    main = builddir.build_dir()
    old = []
    for parts in GENERATED:
        generated = main.joinpath(*parts)
        if not generated.exists():
            raise InputError(f"no {generated} in the main build; {builddir.MAKE_HINT}")
        old += ["-o", _make_safe(generated, "the main build's")]
    # the plant's own code does not change with the gains: compiled once, in the main build
    shared = _shared_plant_objects(main)
    if not shared:
        raise InputError(f"no plant objects in {main / 'hil' / 'obj'}; {builddir.MAKE_HINT}")
    for obj in shared:
        old += ["-o", _make_safe(obj, "the main build's")]
    jobs = max(1, len(os.sched_getaffinity(0)))
    return [
        "make",
        "-C",
        str(root),
        "--no-print-directory",
        f"-j{jobs}",
        f"BUILD={_make_safe(vdir, 'the variant folder')}",
        f"GEN={main / 'gen'}",
        f"LCM_OUT={main / 'lcm'}",
        "DEPS_DONE=1",
        f"PY={_make_safe(Path(sys.executable), 'the Python interpreter')}",
        f"FW_GAINS_DIR={vdir / 'gains'}",
        f"FW_GAINS_HEADER={HEADER}",
        f"PLANT_SHARED_OBJ_DIR={main / 'hil' / 'obj'}",
        *old,
        *(str(g) for g in goals),
    ]


def _make(argv: list[str], log, question: bool = False) -> int:
    """Runs make in a process group of its own, stopped whole (SIGTERM, so that make removes
    what it was writing) if this process is interrupted."""
    env = {k: v for k, v in os.environ.items() if k not in _MAKE_ENV}
    cmd = [argv[0], "-q", *argv[1:]] if question else argv
    try:
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
    except FileNotFoundError:
        raise InputError("--design needs make, which is not installed (make deps)") from None
    try:
        return proc.wait()
    except BaseException:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        raise


def prepare(
    robot_file,
    target_name: str = "posix",
    link: str = "lcm",
    scenarios=(),
    on_build: Callable[[Variant], None] | None = None,
) -> Variant:
    """Generates the design's header and builds what a run of `target_name` over `link` needs,
    if missing or stale. A robot file that does not load or fails the design checks raises
    InputError (what `omnitrack gains check` says), as does one that does not fit one of the
    `scenarios` (Variant.check_scenario); a failed build RunError, naming the log.
    `on_build` is called, under the lock, before make builds anything."""
    robot_file = str(robot_file)
    from omnitrack.design import gains, header
    from omnitrack.design.robot import load_robot

    robot = load_robot(robot_file)
    gs = gains.build(robot)
    text = header.generate(gs)
    vdir = directory(robot_file, robot.sha256)
    firmware, plant = _artefacts(vdir, target_name, link)
    goals = [p for p in (firmware, plant) if p is not None] + _replay_plant(plant, target_name)
    if firmware is not None:
        goals.append(firmware.parent / "board.json")  # where the bench reads the PWM period
    argv = _make_argv(source_root(), vdir, goals)
    variant = Variant(
        robot_file, robot.sha256, vdir, firmware, plant, robot, gs.sampled.warning or None
    )
    for scenario in scenarios:
        variant.check_scenario(scenario)
    make_dir(vdir / "gains")
    with open(vdir / ".lock", "wb") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            path = vdir / "gains" / HEADER
            try:
                current = path.read_text()
            except (OSError, UnicodeDecodeError):
                current = None
            if current != text:
                write_text_atomic(path, text)
            # make is told the main build's generated files are old (-o), so it cannot see that
            # they changed: a variant built against other ones is rebuilt whole (-B).
            stamp = vdir / ".generated.sha256"
            generated = _generated_digest()
            try:
                same_generated = stamp.read_text() == generated
            except OSError:
                same_generated = False
            if not same_generated:
                argv = [*argv[: -len(goals)], "-B", *argv[-len(goals) :]]
                up_to_date = False
            else:
                with open(os.devnull, "wb") as quiet:
                    up_to_date = _make(argv, quiet, question=True) == 0
            if not up_to_date:
                if on_build is not None:
                    on_build(variant)
                with open(variant.log, "w") as log:
                    log.write(f"{shlex.join(argv)}\n")
                    log.flush()
                    status = _make(argv, log)
                if status != 0:
                    raise RunError(
                        f"{robot_file}: the build of its firmware failed (make exit {status}); "
                        f"see {variant.log}"
                    )
                write_text_atomic(stamp, generated)
        finally:
            with contextlib.suppress(OSError):
                fcntl.flock(lock, fcntl.LOCK_UN)
    exe = firmware or plant
    assert exe is not None  # _artefacts gives one or the other
    carried = compiled.compiled_sha256(exe)
    if carried != robot.sha256:
        raise RunError(
            f"{robot_file}: {exe} does not carry its gains (SHA-256 {carried}); see {variant.log}"
        )
    return variant
