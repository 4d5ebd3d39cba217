"""One bench run: the plant and the firmware in lock-step over LCM, then metrics and plots.

The plant sets the pace and records the log; the bench only configures the run, watches the processes, shows
progress and turns the log into DIR/metrics.json, DIR/timing.json and DIR/tracking.png.
"""

import dataclasses
import json
import math
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import lcm

from omnitrack import metrics as run_metrics
from omnitrack.errors import UserError
from omnitrack.hil import lcmtypes, paths, processes
from omnitrack.hil.scenario import CONTROLLERS, Scenario
from omnitrack.util_io import write_json_atomic

LISTEN_TIMEOUT_S = 10.0
RUN_REPEAT_S = 0.25
_run_counter = 0


@dataclasses.dataclass
class Request:
    scenario: Scenario
    controller: str
    plant: str
    out_dir: Path
    duration_s: float | None = None
    firmware: Path | None = None
    realtime: bool = False
    quiet: bool = False
    timeout_s: float | None = None
    step_timeout_s: float = 5.0
    plot: bool = True
    lcm_port: int | None = None  # None: a free port of its own


class RunFailed(UserError):
    def __init__(self, message):
        super().__init__(message, status=1)


def _prefix() -> str:
    global _run_counter
    _run_counter += 1
    return f"OT{os.getpid()}R{_run_counter}_"


def _bench_info(types, req: Request, steps: int):
    sc, robot = req.scenario, req.scenario.robot
    m = types.bench_info_t()
    m.scenario, m.controller, m.plant = sc.name, req.controller, req.plant
    m.seed, m.steps = sc.seed, steps
    m.control_period_s, m.u_limit = robot.control_period_s, sc.u_limit
    m.r_weight = [[float(v) for v in row] for row in robot.R]
    m.divergence_error_m = sc.divergence_error_m
    m.robot_width_m = robot.width_m
    if sc.door is not None:
        m.has_door = 1
        m.door_centre = list(sc.door.centre)
        m.door_heading, m.door_depth_m, m.door_width_m = (
            sc.door.heading_rad,
            sc.door.depth_m,
            sc.door.width_m,
        )
    return m


def _run_control(types, req: Request, steps: int, command: int):
    sc = req.scenario
    m = types.run_control_t()
    m.command = command
    m.scenario = sc.name
    m.robust = 1 if req.controller == "robust" else 0
    m.trajectory = sc.trajectory_code
    m.t0 = sc.t0_s
    m.start_time = 0.0
    m.u_limit = sc.u_limit
    m.x0 = list(sc.start_pose)
    m.steps = steps
    return m


Q20 = 1 << 20
PATH_MAX_SEGMENTS = 32  # OT_PATH_MAX_SEGMENTS
PATH_MIN_DURATION_US = 50000  # OT_PATH_MIN_DURATION_US


def _path_message(types, sc: Scenario):
    """path_t of the scenario's waypoints, in the firmware's Q11.20 (hil/msg/path_t.lcm)."""
    from omnitrack.hil import waypoints

    segments = waypoints.build(sc.waypoints).segments
    if len(segments) > PATH_MAX_SEGMENTS:
        raise UserError(
            f"{sc.path}: path.waypoints: {len(segments)} segments, the firmware holds "
            f"{PATH_MAX_SEGMENTS}"
        )
    m = types.path_t()
    m.n_segments = len(segments)
    m.duration_us = [int(round(seg.duration_s * 1e6)) for seg in segments]
    if min(m.duration_us) < PATH_MIN_DURATION_US or max(m.duration_us) >= 2**31:
        raise UserError(f"{sc.path}: path.waypoints: segments must last 0.05 s to 2147 s")
    coeffs = [[[int(round(c * Q20)) for c in seg.coeff[k]] for seg in segments] for k in range(3)]
    if max(abs(c) for axis in coeffs for row in axis for c in row) >= 2**31:
        raise UserError(f"{sc.path}: path.waypoints: a segment's coefficients exceed Q11.20")
    m.x_q20, m.y_q20, m.th_q20 = coeffs
    return m


def _plant_argv(req: Request, url: str, prefix: str, steps: int, log_path: Path) -> list:
    params = req.scenario.plant_params(req.plant)
    params["steps"] = steps
    argv = [
        paths.require_executable(paths.PLANT_BIN, "plant emulator"),
        "--lcm-url",
        url,
        "--prefix",
        prefix,
        "--log",
        log_path,
        "--progress-every",
        max(1, steps // 200),
        "--step-timeout",
        req.step_timeout_s,
    ]
    for key, value in sorted(params.items()):
        text = (
            ",".join(repr(float(v)) for v in value)
            if isinstance(value, list)
            else (str(int(value)) if isinstance(value, bool) else repr(value))
        )
        argv += ["--set", f"{key}={text}"]
    if req.realtime:
        argv.append("--realtime")
    return argv


class _PlantOutput(threading.Thread):
    """Reads the plant's stdout: `started`, `progress K N`, `result {...}`."""

    def __init__(self, stream):
        super().__init__(daemon=True)
        self.stream = stream
        self.started = threading.Event()
        self.stepped = threading.Event()  # the plant has run the last step
        self.step = 0
        self.result = None
        self.events = queue.Queue()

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
            elif line.startswith("result "):
                self.result = json.loads(line[len("result ") :])


class _Progress:
    def __init__(self, label: str, steps: int, quiet: bool):
        self.label, self.steps, self.quiet = label, steps, quiet
        self.tty = sys.stderr.isatty()
        self.last_decile = -1

    def show(self, step: int):
        if self.quiet:
            return
        pct = 100.0 * step / self.steps
        if self.tty:
            print(
                f"\r  {self.label}: step {step}/{self.steps} ({pct:5.1f} %)",
                end="",
                file=sys.stderr,
                flush=True,
            )
        elif int(pct // 10) > self.last_decile:
            self.last_decile = int(pct // 10)
            print(
                f"  {self.label}: step {step}/{self.steps} ({pct:.0f} %)",
                file=sys.stderr,
                flush=True,
            )

    def done(self):
        if not self.quiet and self.tty:
            print(file=sys.stderr)


def run(req: Request) -> dict:
    """Runs one scenario; returns the metrics, or raises RunFailed with a one-line cause."""
    if req.controller not in CONTROLLERS:
        raise UserError(f"unknown controller '{req.controller}' (robust or nonrobust)")
    sc = req.scenario
    sc.plant_params(req.plant)  # names an unknown plant set before anything starts
    steps = sc.steps(req.duration_s)
    types = lcmtypes.load()
    # The path goes before each start, so the firmware holds it when the run selects it.
    path_msg = _path_message(types, sc).encode() if sc.kind == "waypoints" else None
    firmware = paths.require_executable(
        Path(req.firmware or paths.FIRMWARE_BIN), "firmware executable"
    )
    paths.require_executable(paths.PLANT_BIN, "plant emulator")
    out = Path(req.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log_part, log_path = out / "run.lcmlog.part", out / "run.lcmlog"
    for stale in (log_path, out / "metrics.json", out / "timing.json", out / "tracking.png"):
        stale.unlink(missing_ok=True)

    port = req.lcm_port or processes.free_udp_port()
    url, prefix = processes.lcm_url(port), _prefix()
    label = f"{sc.name} {req.controller}/{req.plant}"
    children = []
    wall0 = time.monotonic()
    failure = None
    plant = None
    cpu = processes.lockstep_cpu()
    try:
        # The plant records the log, so it listens first and sees every message of the run.
        plant = processes.Child(
            "plant",
            _plant_argv(req, url, prefix, steps, log_part),
            out / "plant.stderr.txt",
            stdout=subprocess.PIPE,
            cpu=cpu,
        )
        children.append(plant)
        reader = _PlantOutput(plant.proc.stdout)
        reader.start()
        if not processes.wait_listening(plant.proc, port, LISTEN_TIMEOUT_S):
            raise RunFailed(f"the plant did not start: {plant.last_error_line() or 'no socket'}")
        fw = processes.Child(
            "firmware",
            [firmware, "--lcm-url", url, "--prefix", prefix],
            out / "firmware.stderr.txt",
            cpu=cpu,
        )
        children.append(fw)
        if not processes.wait_listening(fw.proc, port, LISTEN_TIMEOUT_S) and fw.poll() is not None:
            raise RunFailed(
                f"the firmware {processes.describe_exit(fw.poll())} at start: "
                f"{fw.last_error_line()}"
            )
        bus = lcm.LCM(url)
        bus.publish(prefix + "BENCH", _bench_info(types, req, steps).encode())
        start_msg = _run_control(types, req, steps, 1).encode()
        progress = _Progress(label, steps, req.quiet)
        timeout = req.timeout_s or (60.0 + 3.0 * steps * sc.robot.control_period_s)
        next_run = 0.0
        stop_msg, stop_sent = _run_control(types, req, steps, 2).encode(), False
        while True:
            now = time.monotonic()
            if reader.stepped.is_set() and not stop_sent:
                # sent while the plant still records, so the log holds the end of the run
                lcm.LCM(url).publish(prefix + "RUN", stop_msg)
                stop_sent = True
            if bus is not None and not reader.started.is_set() and now >= next_run:
                if path_msg is not None:
                    bus.publish(prefix + "PATH", path_msg)
                bus.publish(prefix + "RUN", start_msg)
                next_run = now + RUN_REPEAT_S
            if bus is not None and reader.started.is_set():
                # An LCM instance also receives: drop it, or its socket takes every message.
                bus = None
            if fw.poll() is not None and not (stop_sent and fw.poll() == 0):
                why = fw.last_error_line()
                raise RunFailed(
                    f"the firmware {processes.describe_exit(fw.poll())} at step "
                    f"{reader.step} of {steps}" + (f": {why}" if why else "")
                )
            code = plant.poll()
            if code is not None:
                reader.join(timeout=2.0)
                if code != 0:
                    why = plant.last_error_line()
                    raise RunFailed(
                        f"the plant {processes.describe_exit(code)}" + (f": {why}" if why else "")
                    )
                break
            if now - wall0 > timeout:
                raise RunFailed(f"timed out after {timeout:.0f} s at step {reader.step} of {steps}")
            try:
                progress.show(reader.events.get(timeout=0.02))
            except queue.Empty:
                pass
        progress.show(steps)
        progress.done()
        if not stop_sent:
            lcm.LCM(url).publish(prefix + "RUN", stop_msg)
    except RunFailed as exc:
        failure = exc
    finally:
        # The plant closes its log on SIGTERM, so what was recorded stays readable.
        for child in reversed(children):
            child.stop(signal.SIGTERM, grace_s=5.0)
        if log_part.exists():
            os.replace(log_part, log_path)
    wall = time.monotonic() - wall0
    if failure is not None:
        raise failure

    result = run_metrics.compute_metrics(log_path)
    timing = {
        "wall_s": wall,
        "plant_loop_wall_s": (reader.result or {}).get("wall_s"),
        "simulated_s": result["simulated_s"],
        "realtime_factor": result["realtime_factor"],
        "stale_commands": (reader.result or {}).get("stale_commands"),
    }
    write_json_atomic(out / "metrics.json", result)
    write_json_atomic(out / "timing.json", timing)
    if req.plot:
        from omnitrack.hil import plots

        plots.tracking_png(log_path, out / "tracking.png", title=label)
    if result["missing_steps"] > 0:
        raise RunFailed(
            f"lost steps: the log holds {result['steps']} of {result['expected_steps']} "
            f"steps ({log_path})"
        )
    if result["disarmed_steps"] > 0:
        raise RunFailed(
            f"the firmware disarmed the bridges in {result['disarmed_steps']} of "
            f"{result['steps']} steps (status error bits 0x{result['status_errors']:04x})"
        )
    if result["diverged"]:
        raise RunFailed(
            f"the run diverged: max position error "
            f"{math.hypot(*result['max_abs_error'][:2]):.3g} m "
            f"(limit {sc.divergence_error_m} m)"
        )
    return result


def summary(result: dict, out_dir: Path, plot: bool = True) -> str:
    m, x = result["mean_abs_error"], result["max_abs_error"]
    lines = [
        f"{result['scenario']}  controller={result['controller']}  plant={result['plant']}  "
        f"steps={result['steps']} ({result['simulated_s']:.1f} s)",
        f"  mean |e|   x {m[0]:.4g} m   y {m[1]:.4g} m   theta {m[2]:.4g} rad",
        f"  max |e|    x {x[0]:.4g} m   y {x[1]:.4g} m   theta {x[2]:.4g} rad",
        f"  energy     int U^T R U dt = {result['energy_uRu']:.4g}   electrical = "
        f"{result['energy_electrical_J']:.4g} J",
        f"  |u|        peak {result['peak_abs_u']:.3g}   saturated {100 * result['saturated_fraction']:.1f} % "
        f"of steps (limit {result['u_limit']:g})",
    ]
    if "door" in result:
        d = result["door"]
        lines.append(
            f"  door frame max path error {d['max_path_error_m']:.4g} m "
            f"(clearance {d['clearance_m']:.4g} m): {'passes' if d['passes'] else 'COLLIDES'}"
        )
    lines.append(f"  real-time factor {result['realtime_factor']:.1f}x")
    files = [f"{out_dir}/metrics.json"] + ([f"{out_dir}/tracking.png"] if plot else [])
    lines.append(f"  {'ok' if result['ok'] else 'NOT OK'}: {', '.join(files)}")
    return "\n".join(lines)
