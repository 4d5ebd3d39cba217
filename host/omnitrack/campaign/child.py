"""One campaign run in a process of its own: `python -m omnitrack.campaign.child RUN.json`.

The worker starts it as the leader of a new process group, so that the plant and the firmware
it starts go with it when the worker kills the group (timeout). If the worker itself dies, the
watchdog below ends the run: no plant or firmware outlives its campaign. The outcome goes to
outcome.json beside RUN.json.
"""

import dataclasses
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from omnitrack.atomic_files import write_json_atomic
from omnitrack.errors import OmnitrackError
from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(0.5)
    os.kill(os.getpid(), signal.SIGTERM)  # unwinds the run: its processes are stopped
    time.sleep(10.0)
    os.killpg(0, signal.SIGKILL)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv) -> int:
    spec_path = Path(argv[0])
    signal.signal(signal.SIGTERM, _interrupt)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()
    spec = json.loads(spec_path.read_text())
    out = spec_path.parent
    outcome: dict[str, Any] = {"status": "error", "message": None, "metrics": None, "timing": None}
    try:
        scenario = load_scenario(spec["scenario"])
        if spec["start_pose"] is not None:
            scenario = dataclasses.replace(scenario, start_pose=tuple(spec["start_pose"]))
        req = Request(
            scenario=scenario,
            controller=spec["controller"],
            plant=spec["plant"],
            out_dir=out,
            duration_s=spec["duration_s"],
            seed=spec["seed"],
            plant_overrides=spec["overrides"],
            transport=spec["link"],
            plot=False,
            timeout_s=spec.get("timeout_s"),
        )
        result = bench.run(req)
        outcome = {
            "status": "ok" if result.ok else "failed",
            "message": result.message,
            "metrics": result.metrics,
            "timing": result.timing,
        }
    except KeyboardInterrupt:
        outcome["message"] = "interrupted"
    except OmnitrackError as exc:
        outcome["message"] = str(exc)
    write_json_atomic(out / "outcome.json", outcome)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
