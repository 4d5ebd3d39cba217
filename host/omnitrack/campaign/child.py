"""One campaign run in a process of its own: `python -m omnitrack.campaign.child RUN.json`.

The worker starts it as the leader of a new process group, so that the plant and the firmware
it starts go with it when the worker kills the group (timeout). If the worker itself dies, the
kernel kills this process (the worker started it with PR_SET_PDEATHSIG), and then the plant and
the firmware, which this process started the same way (omnitrack.hil.processes.Child): no
process of a run outlives its worker. The outcome goes to outcome.json beside RUN.json.
"""

import dataclasses
import signal
import sys
from pathlib import Path
from typing import Any

from omnitrack import input_files
from omnitrack.atomic_files import write_json_atomic
from omnitrack.errors import OmnitrackError
from omnitrack.hil import bench, processes, target, variants
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario
from omnitrack.messages import run_fields


def link_fields(link: str) -> dict:
    """The Request's target and transport for a campaign's link (spec.LINKS)."""
    if link == "qemu":
        return {"target": "qemu", "transport": target.lookup("qemu").default_transport}
    return {"target": "posix", "transport": link}


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv) -> int:
    spec_path = Path(argv[0])
    signal.signal(signal.SIGTERM, _interrupt)
    # A core no other run on this machine holds, or none: a campaign fills every core with
    # runs, and sharing one would slow both.
    processes.LOCKSTEP_CPUS = processes.CpuPool(share_when_full=False)
    out = spec_path.parent
    outcome: dict[str, Any] = {"status": "error", "message": None, "metrics": None, "timing": None}
    try:
        spec = input_files.read_json(spec_path, "campaign run specification")
        scenario = load_scenario(spec["scenario"])
        if spec["start_pose"] is not None:
            scenario = dataclasses.replace(scenario, start_pose=tuple(spec["start_pose"]))
        fields = link_fields(spec["link"])
        if spec.get("design") is not None:
            # built by the campaign before its runs; the bench checks the hash it carries
            variant = variants.locate(
                spec["design"], spec["design_sha256"], fields["target"], fields["transport"]
            )
            fields.update(
                firmware=variant.firmware, plant_executable=variant.plant, design=variant.record
            )
        req = Request(
            scenario=scenario,
            controller=spec["controller"],
            plant=spec["plant"],
            out_dir=out,
            duration_s=spec["duration_s"],
            seed=spec["seed"],
            plant_overrides=spec["overrides"],
            **fields,
            plot=False,
            keep_log=bool(spec.get("keep_log", False)),
            options={
                o.name: spec[o.name]
                for o in run_fields.campaign_options()
                if spec.get(o.name) is not None
            },
            timeout_s=spec.get("timeout_s"),
            plan=None if spec.get("plan") is None else Path(spec["plan"]),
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
