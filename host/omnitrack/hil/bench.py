"""One bench run: the plant and the target in lock-step over a transport, then metrics and plots.

The plant sets the pace and records the log; the bench configures the run, watches the
processes, reports progress to the caller's callback and turns the log into DIR/metrics.json,
DIR/timing.json and DIR/tracking.png. bench.run prints nothing and raises only for bad input,
before anything starts: a run that starts comes back as a Result with a status.
"""

import contextlib
import dataclasses
import itertools
import json
import math
import os
import queue
import secrets
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from omnitrack import builddir
from omnitrack.atomic_files import make_dir, write_json_atomic
from omnitrack.design.ranges import check_pose
from omnitrack.errors import InputError, OmnitrackError, RunError
from omnitrack.hil import compiled, processes, target, transport
from omnitrack.hil.faults import check_windows
from omnitrack.hil.request import Progress, Request, Result, Status
from omnitrack.hil.scenario import CONTROLLERS, DURATION_MAX_S, check_overrides, check_seed
from omnitrack.hil.session import Session
from omnitrack.hil.target import plant_executable
from omnitrack.logs import verdict
from omnitrack.logs.metrics import compute_metrics
from omnitrack.logs.outcome import outcomes
from omnitrack.messages import lcmtypes, plan_message, run_fields

__all__ = ["Progress", "Request", "Result", "Status", "plant_executable", "run"]

LISTEN_TIMEOUT_S = 10.0
MAX_STEPS = 2**31 - 1  # the messages count steps in int32
PACE_MAX = 1000  # the plant's pacing, in times real time
# the longest a run may simulate, wait for in all, and wait for one step's command
LIMITS_S = {
    "duration_s": DURATION_MAX_S,
    "timeout_s": 10 * DURATION_MAX_S,
    "step_timeout_s": 3600.0,
}
_runs = itertools.count(1)  # numbers the runs of this process, for their channel prefixes


def _fault_text(fault: dict) -> str:
    shown = {k: v for k, v in fault.items() if k not in ("kind", "bridges_off")}
    if "cfsr" in shown:
        shown["cfsr"] = f"0x{shown['cfsr']:08x}"
    return ", ".join(f"{k} {v}" for k, v in shown.items()) or "no detail"


PLANT_FACTS_REFUSED = 11  # the plant's exit status (hil/plant/include/plant/lockstep.hpp)


def board_pwm_period(params: dict) -> int:
    return int(params["pwm_period_counts"])


def _build_tree(plant_exe: Path) -> Path | None:
    """The build tree whose plant `plant_exe` is (its hil/ folder's parent), or None: an
    executable named by hand replays with the build directory's."""
    hil = Path(plant_exe).parent
    return hil.parent if hil.name == "hil" else None


def _prefix() -> str:
    return f"OT{os.getpid()}R{next(_runs)}_"


def _plant_argv(exe, join_args, params: dict, steps: int, log_path, req: Request) -> list:
    argv = [
        exe,
        *join_args,
        "--log",
        log_path,
        "--progress-every",
        max(1, steps // 200),
        "--step-timeout",
        req.step_timeout_s,
        "--await-bench",  # the log holds the bench's message before step 0, however busy the bus
    ]
    for key, value in sorted(params.items()):
        text = (
            ",".join(repr(float(v)) for v in value)
            if isinstance(value, list)
            else (str(int(value)) if isinstance(value, bool) else repr(value))
        )
        argv += ["--set", f"{key}={text}"]
    pace = 1 if req.realtime else req.pace
    if pace:
        argv += ["--pace", pace]
    for fault in req.scenario.faults:
        argv += ["--fault", fault.plant_arg()]
    return argv


class _PlantOutput(threading.Thread):
    """Reads the plant's stdout: `started`, `progress K N`, `fault KIND 1|0 SEQ`, `result {...}`."""

    def __init__(self, stream):
        super().__init__(daemon=True)
        self.stream = stream
        self.started = threading.Event()
        self.stepped = threading.Event()  # the plant has run the last step
        self.step = 0
        self.result = None
        self.events: queue.Queue[int] = queue.Queue()
        self.kill = threading.Event()  # a firmware_kill fault began: kill the firmware
        self.restart = threading.Event()  # and ended: start it again
        self.target_fault = threading.Event()  # a target_fault began: send the trigger

    def run(self):
        for raw in self.stream:
            line = raw.decode(errors="replace").strip()
            if line == "started":
                self.started.set()
            elif line.startswith("progress "):
                self.step = int(line.split()[1])
                self.events.put(self.step)
            elif line.startswith("stepped "):
                self.stepped.set()
            elif line.startswith("fault firmware_kill "):
                (self.kill if line.split()[2] == "1" else self.restart).set()
            elif line.startswith("fault target_fault 1 "):
                self.target_fault.set()
            elif line.startswith("result "):
                self.result = json.loads(line[len("result ") :])


def run(
    req: Request,
    on_progress: Callable[[Progress], None] | None = None,
    on_start: Callable[[], None] | None = None,
) -> Result:
    """Runs one scenario. Bad input raises InputError before anything starts; once the run
    starts, failures come back as a Result with status FAILED and a one-line message.
    `on_start` is called once the input is checked, before any process starts."""
    sc = req.scenario
    if req.controller not in CONTROLLERS:
        raise InputError(f"unknown controller '{req.controller}' (robust or nonrobust)")
    sc.check_plant(req.plant)
    seed = sc.seed if req.seed is None else check_seed(req.seed)
    overrides = check_overrides(dict(req.plant_overrides))
    link_type = transport.backend(req.transport)
    if not link_type.links_processes:
        raise InputError(
            f"transport {req.transport} cannot link the plant and the target processes "
            f"(use one of: {', '.join(transport.names(links_processes=True))})"
        )
    if not isinstance(req.options, Mapping):
        raise InputError(f"options: a mapping of run options, got {req.options!r}")
    run_fields.check(req.options, "options")
    if isinstance(req.pace, bool) or not isinstance(req.pace, int) or not 0 <= req.pace <= PACE_MAX:
        raise InputError(f"pace: a whole factor of real time 0..{PACE_MAX}, got {req.pace!r}")
    if req.session is not None and (
        isinstance(req.session, bool)
        or not isinstance(req.session, int)
        or not 1 <= req.session < 2**63
    ):
        raise InputError(f"session: an integer 1..2^63-1, got {req.session!r}")
    for name, most in LIMITS_S.items():
        value = getattr(req, name)
        if value is None:
            continue
        if isinstance(value, bool) or not (
            isinstance(value, (int, float)) and 0 < value < math.inf
        ):
            raise InputError(f"{name}: must be a finite number of seconds > 0, got {value!r}")
        if value > most:
            raise InputError(f"{name}: {value!r} s, more than a run counts (at most {most:g} s)")
    steps = sc.steps(req.duration_s)
    if steps > MAX_STEPS:
        raise InputError(f"{sc.path}: {steps} steps, more than a run counts ({MAX_STEPS})")
    check_pose("start pose", sc.start_pose)
    run_s = sc.duration_s if req.duration_s is None else float(req.duration_s)
    check_windows(sc.path, sc.faults, run_s, sc.robot.control_period_s)
    types = lcmtypes.load()
    plan = None
    if req.plan is not None:
        plan = plan_message.load_plan(req.plan)
        plan_message.check_for(plan, sc)
        if not link_type.carries_plans:
            raise InputError(f"--plan: a timing plan does not travel over {req.transport}")
    if link_type.in_process_target and (req.target != "posix" or req.firmware is not None):
        raise InputError(
            f"transport {req.transport} runs the posix firmware inside the plant: "
            f"not --target {req.target}" + (" or --firmware" if req.firmware is not None else "")
        )
    tgt = target.create(req.target, req.firmware, variant=link_type.firmware_variant)
    if plan is not None and len(plan.rates_q14) > tgt.plan_knots_max:
        raise InputError(
            f"--plan: {len(plan.rates_q14)} knots; target {req.target} takes at most "
            f"{tgt.plan_knots_max}: {tgt.plan_knots_why}"
        )
    tgt.check()
    board = tgt.board()
    plant_exe = builddir.require_executable(
        Path(req.plant_executable or plant_executable()),
        "plant emulator",
        None if req.plant_executable is not None else builddir.MAKE_HINT,
    )
    control_exe = plant_exe if link_type.in_process_target else tgt.executable
    design = _design(req, control_exe)
    # What the executable says it was built for, against its board description and the design.
    robot = compiled.design_robot(design, sc.robot)[0] or sc.robot
    compiled.check_build_facts(control_exe, board, robot.control_period_s, design["sha256"])
    # and what it says over the link when configured, which the plant checks before step 0
    expect_facts = (
        compiled.expect_facts_args(board, robot.control_period_s, design["sha256"], plan)
        if tgt.reports_facts and design["sha256"] is not None
        else []
    )
    # The host build that replays the run, at the target's PWM period with the design's gains
    # (the run's plant's build tree): refused now, before anything starts, if it is not built.
    firmware_options = tgt.run_args(sc.failsafe.firmware_args())
    replay = (
        None
        if tgt.replay_plant is None
        else target.replay_for(board.pwm_period_counts, firmware_options, _build_tree(plant_exe))
    )
    params = sc.plant_params(
        req.plant, pwm_period_counts=board.pwm_period_counts, seed=seed, overrides=overrides
    )
    params["steps"] = steps
    link = transport.create(req.transport, **dict(req.transport_options))
    try:
        tgt.check_link(link)
        if any(f.kind == "target_fault" for f in sc.faults) and not link.can_trigger_faults:
            raise InputError(
                f"{sc.path}: a target_fault needs a link that can carry the trigger (--link can), "
                f"not {req.transport}"
            )
        prefix = _prefix()
        # Random, so that no other run's or forger's messages pass for this run's by chance.
        session_id = req.session if req.session is not None else secrets.randbits(63) or 1
        link.set_session(session_id)
        facts = (board.pwm_period_counts, firmware_options, design["sha256"])
        session = Session(link, prefix, types, req, steps, seed, session_id, facts, plan)
        out = Path(req.out_dir)
        make_dir(out)
        if on_start is not None:
            on_start()
        cpu = processes.LOCKSTEP_CPUS.acquire()
        try:
            return _run(
                _Run(
                    req,
                    on_progress,
                    link,
                    session,
                    tgt,
                    plant_exe,
                    params,
                    steps,
                    out,
                    cpu,
                    design,
                    replay,
                    expect_facts,
                )
            )
        finally:
            processes.LOCKSTEP_CPUS.release(cpu)
    finally:
        link.close()
        tgt.release()


def _design(req: Request, control_exe: Path) -> dict:
    """metrics.json's design: the one asked for, which the executable running the control must
    carry, or else the one it carries, named by a robot file beside the scenario's."""
    if req.design is None:
        robots = Path(req.scenario.robot.path).parent.glob("*.toml")
        return compiled.compiled_design(control_exe, robots)
    name, sha = req.design.get("robot_file"), req.design.get("sha256")
    if not isinstance(name, str) or not (isinstance(sha, str) and len(sha) == 64):
        raise InputError(f"design: a robot file and its SHA-256, got {dict(req.design)!r}")
    carried = compiled.compiled_sha256(control_exe)
    if carried != sha:
        raise InputError(
            f"{control_exe}: not built with the gains of {name} (it carries "
            f"{carried or 'no robot file hash'}, not {sha})"
        )
    return compiled.record(name, sha)


MEMORY_DIR = Path("/dev/shm")  # RAM-backed on Linux: where a log that is not kept is written
MEMORY_PREFIX = "omnitrack-run-"  # then the pid of the bench that made the folder
LOG_BYTES_PER_STEP = 1024  # above a bench log's (725 bytes a step on rose-feasible)


def _memory_for(steps: int) -> bool:
    """Whether MEMORY_DIR can hold a log of `steps` steps twice over (a container's /dev/shm
    may hold only 64 MB)."""
    try:
        if not (MEMORY_DIR.is_dir() and os.access(MEMORY_DIR, os.W_OK | os.X_OK)):
            return False
        free = os.statvfs(MEMORY_DIR)
    except OSError:
        return False
    return free.f_bavail * free.f_frsize >= 2 * LOG_BYTES_PER_STEP * steps


def _clear_memory() -> None:
    """Removes the memory folders of runs whose process is gone (killed: a campaign's dead
    worker's), which would otherwise hold their logs in RAM until the machine restarts."""
    try:
        folders = list(MEMORY_DIR.glob(f"{MEMORY_PREFIX}*-*"))
    except OSError:
        return
    for folder in folders:
        pid = folder.name[len(MEMORY_PREFIX) :].split("-", 1)[0]
        try:
            if not pid.isdigit() or folder.is_symlink() or folder.stat().st_uid != os.getuid():
                continue
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(folder, ignore_errors=True)
        except (OSError, OverflowError):
            pass  # another user's process, or a folder gone meanwhile


@dataclasses.dataclass
class _Run:
    """One run's parts, from run() to the steps below: what was checked and made for it."""

    req: Request
    on_progress: Callable[[Progress], None] | None
    link: Any  # transport.Transport
    session: Session
    tgt: Any  # target.Target
    plant_exe: Path
    params: dict
    steps: int
    out: Path
    cpu: int | None
    design: dict
    replay: list | None  # the argv of the host build that replays it (logs/replay.py)
    expect_facts: list  # the plant's --expect-facts, or nothing for a target that reports none

    def failed(self, message, metrics=None, timing=None) -> Result:
        return Result(Status.FAILED, self.req.label, self.out, message, metrics, timing, self.cpu)


@dataclasses.dataclass
class _Processes:
    """The processes of a run and what the bench learns of them while it supervises them."""

    children: list = dataclasses.field(default_factory=list)
    plant: Any = None  # processes.Child
    reader: Any = None  # _PlantOutput
    fw: Any = None  # processes.Child; None in SIL, whose firmware is in the plant's process
    fw_usage: dict | None = None
    killed: bool = False  # the firmware_kill fault's window: the firmware is down on purpose
    target_saw: dict = dataclasses.field(default_factory=dict)
    target_args: list = dataclasses.field(default_factory=list)  # the link's, then the failsafe's


def _run(run: _Run) -> Result:
    """The run, its log in out/run.lcmlog; a log that is not kept (a campaign's), in memory: a
    private folder of the RAM-backed MEMORY_DIR where it has room, removed once the run is
    scored, so that its hundreds of megabytes never reach the disk."""
    if run.req.keep_log or not _memory_for(run.steps):
        return _run_logged(run, log_dir=None)
    _clear_memory()
    scratch = Path(tempfile.mkdtemp(prefix=f"{MEMORY_PREFIX}{os.getpid()}-", dir=MEMORY_DIR))
    try:
        result = _run_logged(run, log_dir=scratch)
        if not result.ok:
            # a run that failed before it was scored keeps its log, for the post-mortem
            for name in ("run.lcmlog", "run.lcmlog.part"):
                if (scratch / name).is_file():
                    shutil.move(scratch / name, Path(result.out_dir) / "run.lcmlog")
                    break
        return result
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _run_logged(run: _Run, *, log_dir) -> Result:
    """Start, supervise, stop, score and judge: the run with its log in `log_dir` (None: the
    run's own folder)."""
    out = run.out
    logs = out if log_dir is None else log_dir
    log_part, log_path = logs / "run.lcmlog.part", logs / "run.lcmlog"
    for stale in (
        out / "run.lcmlog",
        out / "metrics.json",
        out / "timing.json",
        out / "tracking.png",
    ):
        stale.unlink(missing_ok=True)
    procs = _Processes()
    wall0 = time.monotonic()
    try:
        _start(run, procs, log_part)
        _supervise(run, procs, wall0)
    except RunError as exc:
        return run.failed(str(exc))
    finally:
        # The plant closes its log on SIGTERM, so what was recorded stays readable.
        for child in reversed(procs.children):
            child.stop(signal.SIGTERM, grace_s=5.0)
        if log_part.exists():
            os.replace(log_part, log_path)
    wall = time.monotonic() - wall0
    try:
        metrics, timing = _score(run, procs, log_path, wall)
    except OmnitrackError as exc:
        return run.failed(f"the run's log cannot be scored: {exc}")
    return _judge(run, metrics, timing, log_path)


def _firmware_args(run: _Run) -> list:
    return run.tgt.run_args(run.req.scenario.failsafe.firmware_args())


def _start_target(run: _Run, procs: _Processes, env: dict, restart: bool = False):
    err = run.out / ("firmware-restarted.stderr.txt" if restart else "firmware.stderr.txt")
    where = run.cpu if run.tgt.share_core else None
    # An LCM firmware says what it is once subscribed: before, its LCM instance may be in the
    # self-test that drops every other message (a PATH sent then would be lost to it).
    heard = run.link.name == "lcm" and run.tgt.reports_facts
    watch = run.link.watch(run.session.prefix + "FACTS") if heard else contextlib.nullcontext()
    with watch as facts:
        child = processes.Child(
            "firmware", run.tgt.command(procs.target_args), err, cpu=where, env=env
        )
        procs.children.append(child)
        joined = run.link.wait_target_joined(child.proc, LISTEN_TIMEOUT_S)
        if joined and facts is not None:
            joined = facts.wait(child.proc, LISTEN_TIMEOUT_S)
    if not joined and child.poll() is not None:
        raise RunError(
            f"the firmware {processes.describe_exit(child.poll())} at start: "
            f"{child.last_error_line()}"
        )
    return child


def _env(run: _Run) -> dict:
    # The environment, unlike the command line, is readable only by this user's processes.
    from omnitrack.messages import protocol  # generated: imported once a run needs it

    return {**os.environ, protocol.ENV_SESSION: f"{run.session.session:016x}"}


def _start(run: _Run, procs: _Processes, log_part: Path) -> None:
    """The plant, listening and logging, and the target (before or after it, as the link
    needs); then the run's first messages."""
    link, env = run.link, _env(run)
    link.prepare(run.out)
    plant_args = link.plant_args(run.session.prefix)
    procs.target_args = [*link.target_args(run.session.prefix), *_firmware_args(run)]
    if link.in_process_target:
        plant_args = [*plant_args, *_firmware_args(run)]
    plant_args = [*plant_args, *run.expect_facts]
    if link.target_first and not link.in_process_target:
        procs.fw = _start_target(run, procs, env)
    # The plant records the log, so it listens first and sees every message of the run. It
    # listens once it has sent its first PLANT: before, its LCM instance may be in the
    # self-test that drops every other message (the BENCH, sent once, would be lost).
    with link.watch(run.session.prefix + "PLANT") as first_plant:
        plant = processes.Child(
            "plant",
            _plant_argv(run.plant_exe, plant_args, run.params, run.steps, log_part, run.req),
            run.out / "plant.stderr.txt",
            stdout=subprocess.PIPE,
            cpu=run.cpu,
            env=env,
        )
        procs.children.append(plant)
        procs.plant = plant
        procs.reader = _PlantOutput(plant.proc.stdout)
        procs.reader.start()
        if not (
            link.wait_joined(plant.proc, LISTEN_TIMEOUT_S)
            and first_plant.wait(plant.proc, LISTEN_TIMEOUT_S)
        ):
            why = plant.last_error_line() or "it never listened"
            raise RunError(f"the plant did not start: {why}")
    if procs.fw is None and not link.in_process_target:
        procs.fw = _start_target(run, procs, env)
    run.session.begin()


def _target_fault_text(fault: dict, step: int, steps: int) -> str:
    off = fault.get("bridges_off")
    return (
        f"the target took a {fault.get('kind', 'fault')} near step {step} of {steps}; "
        + (
            "its last command had the bridges off"
            if off
            else "its last command did NOT have the bridges off"
            if off is False
            else "no bridge command heard"
        )
        + f" ({_fault_text(fault)})"
    )


def _supervise(run: _Run, procs: _Processes, wall0: float) -> None:
    """Until the plant has stepped the run through and exited: the session's messages, the
    faults the plant asks for (the firmware killed and restarted, a target fault triggered),
    and a firmware, plant or target that fails, or a run past its timeout, as a RunError."""
    req, link, session, reader, plant = run.req, run.link, run.session, procs.reader, procs.plant
    steps, label = run.steps, req.label
    timeout = req.timeout_s or (60.0 + 3.0 * steps * req.scenario.robot.control_period_s)
    while True:
        now = time.monotonic()
        stepped = reader.stepped.is_set()
        fw = procs.fw
        if stepped and procs.fw_usage is None and fw is not None and not procs.killed:
            # where the firmware process's time went (make bench-hil), before it is stopped
            procs.fw_usage = processes.usage(fw.pid)
        session.tick(now, reader.started.is_set(), stepped)
        if fw is None:
            pass  # SIL: the plant kills and keeps down the firmware it runs itself
        elif reader.kill.is_set() and not procs.killed:
            fw.proc.kill()  # as a reset or a crash would: no chance to tidy up
            fw.proc.wait()
            procs.killed = True
        if fw is not None and reader.restart.is_set() and procs.killed:
            reader.restart.clear()
            fw = procs.fw = _start_target(run, procs, _env(run), restart=True)
            procs.killed = False
        if (
            fw is not None
            and not procs.killed
            and fw.poll() is not None
            and not (session.stop_sent and fw.poll() == 0)
        ):
            why = fw.last_error_line()
            raise RunError(
                f"the firmware {processes.describe_exit(fw.poll())} at step "
                f"{reader.step} of {steps}" + (f": {why}" if why else "")
            )
        if reader.target_fault.is_set():
            reader.target_fault.clear()
            link.trigger_target_fault()
        fault = link.fault_seen()
        if fault is not None:
            raise RunError(_target_fault_text(fault, reader.step, steps))
        code = plant.poll()
        if code is not None:
            reader.join(timeout=2.0)
            if code == PLANT_FACTS_REFUSED:
                # the firmware is not what the bench was given: bad input, before step 0
                raise InputError(f"{run.tgt.executable}: {plant.last_error_line()}")
            if code != 0:
                why = plant.last_error_line()
                raise RunError(
                    f"the plant {processes.describe_exit(code)}" + (f": {why}" if why else "")
                )
            break
        if now - wall0 > timeout:
            raise RunError(f"timed out after {timeout:.0f} s at step {reader.step} of {steps}")
        try:
            step = reader.events.get(timeout=0.02)
        except queue.Empty:
            continue
        if run.on_progress is not None:
            run.on_progress(Progress(label, step, steps))
    if run.on_progress is not None:
        run.on_progress(Progress(label, steps, steps))
    session.end()
    procs.target_saw = run.tgt.collect()  # before the target is stopped: what it kept of the run


def _score(run: _Run, procs: _Processes, log_path: Path, wall: float) -> tuple[dict, dict]:
    """metrics.json and timing.json of the run: the log scored, the faults' outcomes measured,
    and what the plant and the target reported beside the log."""
    sc = run.req.scenario
    scoring = time.monotonic()
    robot, unknown = compiled.design_robot(run.design, sc.robot)
    metrics = compute_metrics(log_path, design=robot, design_unknown=unknown, replay=run.replay)
    if sc.faults:
        metrics["faults"] = outcomes(
            log_path, sc.faults, board_pwm_period(run.params), run.session.session
        )
    plant_result = (procs.reader.result if procs.reader is not None else None) or {}
    # What the plant counted: not in the log, so in timing.json, beside the other run facts.
    plant_saw = {
        key: plant_result[key]
        for key in ("foreign", "malformed", "conflicts", "safe_commands", "free_run_steps")
        if key in plant_result
    }
    timing = {
        "wall_s": wall,
        # the scoring of the log (and of the faults' outcomes), after the run
        "score_s": time.monotonic() - scoring,
        "plant_loop_wall_s": plant_result.get("wall_s"),
        # SIL: the firmware's and the plant's own time within the plant's loop
        **({"sil": plant_result["sil"]} if "sil" in plant_result else {}),
        # the plant's loop: its integration, its waits for the replies, its CPU time and sleeps
        **({"plant_loop": plant_result["loop"]} if "loop" in plant_result else {}),
        **({"firmware_usage": procs.fw_usage} if procs.fw_usage is not None else {}),
        "simulated_s": metrics["simulated_s"],
        "realtime_factor": metrics["link"]["realtime_factor"],
        "stale_commands": plant_result.get("stale_commands"),
        "plant_saw": plant_saw,
        "cpu": run.cpu,
        **run.link.report(),
        **procs.target_saw,
    }
    # the log does not carry the design: metrics.json has it beside what the log gives
    metrics["design"] = run.design
    # what describes the link, not the run: the score is the rest (logs/metric_registry.py)
    metrics["link"].update(
        name=run.link.name,
        wall_s=wall,
        stale_commands=plant_result.get("stale_commands"),
        plant_saw=plant_saw,
        **run.link.report(),
    )
    return metrics, timing


def _judge(run: _Run, metrics: dict, timing: dict, log_path: Path) -> Result:
    """The verdict (logs/verdict.py), with the faults' outcomes and what the plant saw, which
    the log does not hold; metrics.json, timing.json and the figure written; a log not kept
    removed."""
    req, out = run.req, run.out
    not_ok = verdict.judge(metrics, timing["plant_saw"])
    metrics["ok"] = not_ok is None
    write_json_atomic(out / "metrics.json", metrics)
    write_json_atomic(out / "timing.json", timing)
    if req.plot:
        from omnitrack.logs import plot  # matplotlib loads only for a run that draws

        plot.tracking_png(log_path, out / "tracking.png", title=req.label)
    if not req.keep_log:
        log_path.unlink(missing_ok=True)  # scored: a campaign keeps the metrics, not the log
    if not_ok is not None:
        return run.failed(not_ok, metrics, timing)
    return Result(Status.OK, req.label, out, None, metrics, timing, run.cpu)
