"""--link sil (the firmware inside the plant's process) against the LCM bench (the firmware as a
process of its own): for every scenario and the same seed, the commands of run.lcmlog's
ACTUATORS are the same byte for byte, and so are metrics.json's figures but the real-time factor."""

import sys
from pathlib import Path

import pytest

from hil_support import ROOT, SCENARIOS
from omnitrack.errors import InputError
from omnitrack.hil import bench
from omnitrack.hil.request import Request
from omnitrack.hil.scenario import load_scenario

sys.path.insert(0, str(ROOT / "scripts"))
import compare_runs  # noqa: E402

SEED = 11
DURATION_S = 10.0


def _run(tmp: Path, name: str, transport: str, **kw):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    req = Request(
        scenario=scenario,
        controller="robust",
        plant=scenario.default_plant,
        out_dir=tmp / transport / name,
        duration_s=min(DURATION_S, scenario.duration_s),
        seed=SEED,
        transport=transport,
        plot=False,
        **kw,
    )
    return bench.run(req)


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIOS.glob("*.toml")))
def test_sil_commands_and_metrics_equal_the_lcm_bench(tmp_path, name):
    lcm_run = _run(tmp_path, name, "lcm")
    sil_run = _run(tmp_path, name, "sil")
    assert sil_run.ok == lcm_run.ok, (lcm_run.message, sil_run.message)
    a = compare_runs.actuators(lcm_run.out_dir / "run.lcmlog")
    b = compare_runs.actuators(sil_run.out_dir / "run.lcmlog")
    assert len(a) >= 1000
    first = next((k for k, (x, y) in enumerate(zip(a, b)) if x != y), None)
    assert first is None, f"the commands differ first at #{first}"
    assert len(a) == len(b)
    assert compare_runs.compare(lcm_run.out_dir, sil_run.out_dir) == []
    # No firmware process ran: the plant's stderr is the only one.
    assert not (sil_run.out_dir / "firmware.stderr.txt").exists()


def test_sil_refuses_another_target(tmp_path):
    with pytest.raises(InputError, match="inside the plant"):
        _run(tmp_path, "circle", "sil", target="standin")
