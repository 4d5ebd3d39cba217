"""Which robot file's gains an executable carries: the generated header embeds the robot file's
SHA-256 (OT_GAINS_ROBOT_SHA256), which the firmware, the SIL plant and the STM32 image keep as
a string. metrics.json records it as the run's design."""

import hashlib
import re
from pathlib import Path
from typing import TYPE_CHECKING

from omnitrack import input_files
from omnitrack.errors import InputError

if TYPE_CHECKING:  # the design's modules are loaded only where a robot file is read
    from omnitrack.design.robot import Robot

EXECUTABLE_MAX_BYTES = 256 * 2**20  # far above any firmware or plant build

_SHA256 = re.compile(rb"(?<![0-9a-f])[0-9a-f]{64}(?![0-9a-f])")


def compiled_sha256(executable: Path) -> str | None:
    """The robot file hash the executable says it carries: that of its build facts, or else the
    one hash found in it; None if it carries none or several, or cannot be read."""
    facts = build_facts(executable)
    if facts is not None:
        return facts["robot_sha256"]
    try:
        data = input_files.read_bytes(executable, "executable", EXECUTABLE_MAX_BYTES)
    except InputError:
        return None
    found = set(_SHA256.findall(data))
    return found.pop().decode() if len(found) == 1 else None


_BOARD = re.compile(
    rb"omnitrack-board name=([A-Za-z0-9_.-]{1,64}) pwm_period_counts=([0-9]{1,9})\0"
)
_GAINS = re.compile(
    rb"omnitrack-gains control_period_us=([0-9]{1,9}) robot_sha256=([0-9a-f]{64})\0"
)


def build_facts(executable: Path) -> dict | None:
    """What the executable says it was built for (firmware/boards/posix/ot_board_posix.c,
    firmware/core/ot_gains.c): board, PWM period, control period and robot file hash; None
    where it says none of it, or says it twice over differently (a stand-in, an image whose
    linker kept neither)."""
    try:
        data = input_files.read_bytes(executable, "executable", EXECUTABLE_MAX_BYTES)
    except InputError:
        return None
    boards, gains = set(_BOARD.findall(data)), set(_GAINS.findall(data))
    if len(boards) != 1 or len(gains) != 1:
        return None
    (name, pwm), (period, sha) = boards.pop(), gains.pop()
    return {
        "board": name.decode(),
        "pwm_period_counts": int(pwm),
        "control_period_us": int(period),
        "robot_sha256": sha.decode(),
    }


def check_build_facts(executable: Path, board, control_period_s: float, sha256) -> None:
    """Refuses (InputError, before the run starts) an executable whose own facts differ from
    the board description beside it or from the design the run was given: a board.json of
    another PWM period, another control period, another robot file's gains."""
    facts = build_facts(executable)
    if facts is None:
        return
    said = []
    if (facts["board"], facts["pwm_period_counts"]) != (board.name, board.pwm_period_counts):
        said.append(
            f"board {facts['board']} at PWM period {facts['pwm_period_counts']}, where its "
            f"board description says {board.name} at {board.pwm_period_counts}"
        )
    if facts["control_period_us"] != round(control_period_s * 1e6):
        said.append(
            f"a control period of {facts['control_period_us']} us, where the design's is "
            f"{round(control_period_s * 1e6)} us"
        )
    if sha256 is not None and facts["robot_sha256"] != sha256:
        said.append(f"the gains of robot file {facts['robot_sha256']}, not of {sha256}")
    if said:
        raise InputError(f"{executable}: built for " + "; and ".join(said) + ": refused")


def expect_facts_args(board, control_period_s: float, sha256: str, plan=None) -> list[str]:
    """The plant's --expect-facts: what the firmware must say over the link, when configured,
    that it was built for (firmware/proto/ot_facts.h), which the plant refuses the run before
    its first sample otherwise; and the timing plan (messages/plan_message.Plan) it must hold,
    which step 0 waits for."""
    knots, crc = (0, 0) if plan is None else (len(plan.rates_q14), plan.crc32)
    return [
        "--expect-facts",
        f"board={board.name},pwm_period_counts={board.pwm_period_counts},"
        f"control_period_us={round(control_period_s * 1e6)},robot_sha256={sha256},"
        f"plan_knots={knots},plan_crc32={crc}",
    ]


def file_sha256(path: Path) -> str | None:
    """The SHA-256 of a robot file; None for what cannot be one (a FIFO among the robot
    files is skipped, not waited on)."""
    try:
        return hashlib.sha256(input_files.read_bytes(path, "robot file")).hexdigest()
    except InputError:
        return None


def record(robot_file: str | None, sha256: str | None) -> dict:
    """metrics.json's `design`: the robot file whose header the control was built with, and the
    SHA-256 of its bytes (None where unknown)."""
    return {"robot_file": robot_file, "sha256": sha256}


def compiled_design(executable: Path, robot_files) -> dict:
    """The design an executable carries, named by the first of `robot_files` (sorted) with
    that hash, or with no file when none has it."""
    sha = compiled_sha256(executable)
    if sha is None:
        return record(None, None)
    for robot in sorted(robot_files):
        if file_sha256(robot) == sha:
            return record(str(robot), sha)
    return record(None, sha)


def design_robot(design: dict, scenario_robot: "Robot"):
    """The robot file of a run's design record, loaded for Theorem 1: (Robot, None), or (None,
    why not). An executable that carries no hash (the stand-in) runs the scenario's."""
    if design["sha256"] is None:
        return scenario_robot, None
    if design["robot_file"] is None:
        return (
            None,
            f"the controller's gains (SHA-256 {design['sha256']}) are no known robot file's",
        )
    from omnitrack.design.robot import load_robot

    try:
        robot = load_robot(design["robot_file"])
    except InputError as exc:
        return None, str(exc)
    if robot.sha256 != design["sha256"]:
        return None, f"{design['robot_file']} has changed since the controller was built from it"
    return robot, None
