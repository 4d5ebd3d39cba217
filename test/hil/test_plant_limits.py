"""The host's ranges against the plant's own limits (hil/plant/src/params.cpp, faults.cpp): what
the host's readers accept, the plant accepts too, at either end of each range; and every value
the plant refuses, the host has refused first (so a run never ends with "the plant did not
start" for a value a file or a flag gave)."""

import math
import subprocess

import pytest

from hil_support import PLANT
from omnitrack.design import ranges
from omnitrack.errors import InputError
from omnitrack.hil import faults, plant_sets
from omnitrack.hil.scenario import SEED_MAX, U_LIMIT

# values on either side of where the plant's own conditions fall (> 0, >= 0, whole, 0 or 1,
# within its integers' 2e9), and far beyond any range
PROBES = (-1e300, -1.0, -1e-9, 0.0, 1e-12, 0.5, 1.0, 1.5, 2.0, 2.5, 2e9, 2e9 + 1, 3e9, 1e300)


def _plant(*args):
    return subprocess.run(
        [str(PLANT), "--derivative", "0,0,0", *args], capture_output=True, text=True, timeout=60
    )


def _text(key, value):
    """A value as the bench writes it on the plant's command line (bench._plant_argv)."""
    if plant_sets.PLANT_ONLY_KEYS.get(key):
        return ",".join(repr(float(value)) for _ in range(3))
    return str(value) if isinstance(value, int) else repr(float(value))


def _host_accepts(key, value) -> bool:
    raw = [value] * 3 if plant_sets.PLANT_ONLY_KEYS.get(key) else value
    try:
        plant_sets.check_overrides({key: raw})
    except InputError:
        return False
    return True


def test_every_plant_parameter_has_a_host_range():
    keys = set(plant_sets.ROBOT_KEYS) | set(plant_sets.PLANT_ONLY_KEYS)
    assert keys == set(ranges.PLANT)


@pytest.mark.parametrize("key", sorted(ranges.PLANT))
def test_the_plant_takes_either_end_of_each_host_range(plant_bin, key):
    rng = ranges.PLANT[key]
    for value in (rng.low, rng.high):
        value = rng.check(key, value)
        proc = _plant("--set", f"{key}={_text(key, value)}")
        assert proc.returncode == 0, f"{key}={value}: {proc.stderr}"


@pytest.mark.parametrize("key", sorted(ranges.PLANT))
def test_what_the_plant_refuses_the_host_refused_first(plant_bin, key):
    for value in PROBES:
        proc = _plant("--set", f"{key}={_text(key, value)}")
        if proc.returncode != 0:
            assert key in proc.stderr, proc.stderr  # refused for this key, not another
            assert not _host_accepts(key, value), f"{key}={value}: the plant refuses it"


def test_the_run_values_the_bench_sets_are_taken_at_their_ends(plant_bin):
    for text in (
        f"u_limit={U_LIMIT.low!r}",
        f"u_limit={U_LIMIT.high!r}",
        f"seed={SEED_MAX}",
        f"x0={-ranges.POSITION_MAX_M!r},{ranges.POSITION_MAX_M!r},{ranges.ANGLE_MAX_RAD!r}",
        "steps=864000000",  # a day at the shortest control period, 100 us
    ):
        proc = _plant("--set", text)
        assert proc.returncode == 0, f"{text}: {proc.stderr}"


@pytest.mark.parametrize("kind", sorted(faults.KINDS))
def test_the_plant_parses_every_fault_the_host_takes(plant_bin, kind):
    params = faults.KINDS[kind]
    for end in (1, 2):  # each parameter at its low, then at its high end
        values = ",".join(
            f"{k}={int(p[end])}" if k in faults.INTEGER_PARAMS else f"{k}={float(p[end])!r}"
            for k, p in params.items()
        )
        spec = f"{kind}:{faults.START_MAX_S!r}:{faults.START_MAX_S!r}" + (
            f":{values}" if values else ""
        )
        proc = _plant("--fault", spec)
        # a link fault parses, then waits for a lock-step run
        assert proc.returncode == 0 or "needs the lock-step" in proc.stderr, proc.stderr
    assert math.isfinite(faults.START_MAX_S)
