"""A gains header is a function of its robot file alone: byte-identical under every OpenBLAS
kernel this CPU runs (numpy picks its kernels by CPU, and LAPACK's last bits follow them)."""

import hashlib
import os
import subprocess
import sys

import pytest

from host_support import ROOT

KERNELS = ("Prescott", "Nehalem", "SandyBridge", "Haswell", "SkylakeX", "Zen")

# Perturbed variants of the paper's robot: other weights, gains, loads and designs, so that the
# test covers more than the four shipped files (substitutions on gains/paper_robot.toml).
VARIANTS = {
    "r-full": (
        "r_weight = [1.24, 1.24, 0.84]",
        "r_weight = [[1.3, 0.2, 0.1], [0.2, 1.1, 0], [0.1, 0, 0.9]]",
    ),
    "load-kd": ("mass_kg = 40.0", "mass_kg = 47.3"),
    "hinf-kd": ("gamma = 1.0 ", 'design = "hinf" # gamma = 1.0 '),
}

# Builds every robot file named on its command line in one process and prints, per file, the
# header's sha256, then the OpenBLAS kernel that numpy ran.
BUILD_ALL = """
import ctypes, glob, hashlib, os, sys
import numpy
from omnitrack.design import gains, header
from omnitrack.design.robot import load_robot
for path in sys.argv[1:]:
    text = header.generate(gains.build(load_robot(path)))
    print(os.path.basename(path), hashlib.sha256(text.encode()).hexdigest())
lib = glob.glob(os.path.join(os.path.dirname(numpy.__file__) + ".libs", "libscipy_openblas*"))
core = ctypes.CDLL(lib[0]).scipy_openblas_get_corename64_
core.restype = ctypes.c_char_p
print("kernel", core().decode())
"""


SHIPPED = sorted(str(p) for p in (ROOT / "gains").glob("*.toml"))


@pytest.fixture(scope="module")
def robot_files(tmp_path_factory):
    out = tmp_path_factory.mktemp("variants")
    paper = (ROOT / "gains" / "paper_robot.toml").read_text()
    files = list(SHIPPED)
    for name, (old, new) in VARIANTS.items():
        assert old in paper, name
        path = out / f"variant_{name.replace('-', '_')}.toml"
        text = paper.replace(old, new).replace("paper_robot", path.stem)
        if name.endswith("kd"):
            text = text.replace("kd_per_s = [1.64, 1.64, 2.11]", "kd_per_s = [1.9, 1.7, 2.4]")
        path.write_text(text)
        files.append(str(path))
    return files


def _build_under(kernel, files):
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel}
    proc = subprocess.run(
        [sys.executable, "-c", BUILD_ALL, *files],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    if proc.returncode < 0:
        return None  # SIGILL: this CPU lacks the kernel's instructions
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split("\n")
    return dict(ln.split(" ", 1) for ln in lines if ln)


def test_every_header_is_byte_identical_under_every_blas_kernel(robot_files):
    results = {k: r for k in KERNELS if (r := _build_under(k, robot_files)) is not None}
    kernels_run = {r.pop("kernel") for r in results.values()}
    # the test means something only if numpy really ran different kernels
    assert len(kernels_run) >= 3, kernels_run
    first = next(iter(results.values()))
    assert len(first) == len(robot_files)
    for kernel, hashes in results.items():
        assert hashes == first, kernel


def test_the_committed_headers_are_those_of_another_kernel():
    hashes = _build_under("Prescott", SHIPPED)
    hashes.pop("kernel")
    for name, digest in hashes.items():
        committed = ROOT / "gains" / name.replace(".toml", "_gains.h")
        assert hashlib.sha256(committed.read_bytes()).hexdigest() == digest, name
