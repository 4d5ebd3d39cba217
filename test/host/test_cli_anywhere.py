"""The command from anywhere: from a folder outside the checkout, and as a wheel installed in a
venv of its own, it finds its data files and its build from where the package is, never from
the current directory; what needs the compiled parts says so in one line, with status 2."""

import importlib.metadata
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from host_support import PAPER_ROBOT, ROOT
from omnitrack import builddir
from omnitrack.campaign.spec import load_campaign
from omnitrack.hil.scenario import load_scenario

CIRCLE = ROOT / "hil" / "scenarios" / "circle.toml"
SMOKE = ROOT / "hil" / "campaigns" / "smoke.toml"
CHECKOUT = [sys.executable, "-m", "omnitrack"]


def _env(**extra) -> dict:
    """The caller's environment without the tests' build setting: the package finds its own."""
    env = {k: v for k, v in os.environ.items() if k not in (builddir.ENV_VAR, "PYTHONPATH")}
    env.update(extra)
    return env


def _run(argv, cwd, env=None, timeout=120):
    return subprocess.run(
        [str(a) for a in argv],
        cwd=cwd,
        env=env or _env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def _ok(proc):
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    return proc


@pytest.fixture
def elsewhere(tmp_path):
    assert not tmp_path.resolve().is_relative_to(ROOT)
    return tmp_path


@pytest.fixture(scope="module")
def bench_log(tmp_path_factory):
    """One short run of the shipped circle from outside the checkout: its output folder."""
    if not (ROOT / "build" / "hil" / "omnitrack-plant").is_file():
        pytest.skip("needs the build (make)")
    cwd = tmp_path_factory.mktemp("run")
    _ok(_run([*CHECKOUT, "hil", "run", CIRCLE, "--duration", "1", "--out", "d"], cwd))
    assert (cwd / "d" / "metrics.json").is_file()
    return cwd / "d"


def test_help_and_the_gains_need_no_build(elsewhere):
    """Nothing the parser imports loads generated code: a checkout without its build."""
    env = _env(**{builddir.ENV_VAR: str(elsewhere / "no-build")})
    assert "gains" in _ok(_run([*CHECKOUT, "--help"], elsewhere, env)).stdout
    _ok(_run([*CHECKOUT, "gains", "build", PAPER_ROBOT, "-o", "x.h"], elsewhere, env))
    assert (elsewhere / "x.h").is_file()
    _ok(_run([*CHECKOUT, "gains", "check", PAPER_ROBOT, "x.h"], elsewhere, env))


def test_the_checkout_runs_from_another_folder(bench_log, elsewhere):
    """The build is the checkout's own (bench_log ran there), paths on the command line are
    the caller's."""
    shutil.copy(bench_log / "run.lcmlog", elsewhere / "run.lcmlog")
    assert "telemetry_t" in _ok(_run([*CHECKOUT, "log", "info", "run.lcmlog"], elsewhere)).stdout


def test_shipped_files_name_their_paths_from_the_project(elsewhere, monkeypatch):
    monkeypatch.chdir(elsewhere)
    scenario = load_scenario(CIRCLE)
    assert Path(scenario.robot.path).resolve() == PAPER_ROBOT
    campaign = load_campaign(SMOKE)
    assert [Path(s).resolve() for s in campaign.scenarios] == [CIRCLE]


def test_other_files_name_theirs_from_the_current_folder(elsewhere, monkeypatch):
    (elsewhere / "robots").mkdir()
    shutil.copy(PAPER_ROBOT, elsewhere / "robots" / "mine.toml")
    text = CIRCLE.read_text().replace('"gains/paper_robot.toml"', '"robots/mine.toml"')
    (elsewhere / "mine.toml").write_text(text)
    monkeypatch.chdir(elsewhere)
    assert load_scenario("mine.toml").robot.path == "robots/mine.toml"


def _offline_build() -> bool:
    """Whether this venv builds the wheel itself: setuptools with bdist_wheel (70.1 on, or the
    wheel package) and lcm-gen's wheel; else pip fetches the build requirements."""
    try:
        version = importlib.metadata.version("setuptools")
    except importlib.metadata.PackageNotFoundError:
        return False
    major, minor = (int(x) for x in version.split(".")[:2])
    has_wheel = (major, minor) >= (70, 1) or importlib.util.find_spec("wheel") is not None
    return has_wheel and importlib.util.find_spec("lcm") is not None


def _source_copy(dest: Path) -> Path:
    """The checkout's files (tracked or not, less the ignored), so that the wheel's build
    writes into a folder of its own."""
    listed = subprocess.run(
        ["git", "-C", str(ROOT), "ls-files", "-z", "-co", "--exclude-standard"],
        capture_output=True,
        check=True,
    ).stdout.decode()
    for rel in filter(None, listed.split("\0")):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


@pytest.fixture(scope="session")
def installed(tmp_path_factory):
    """A venv with the wheel installed, its dependencies seen in this venv's site-packages
    (a path, not a site dir: the editable install's .pth there stays unread)."""
    if shutil.which("git") is None:
        pytest.skip("needs git to list the checkout's files")
    top = tmp_path_factory.mktemp("wheel")
    src = _source_copy(top / "src")
    isolation = ["--no-build-isolation"] if _offline_build() else []
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    _ok(_run([*pip, "wheel", "--no-deps", *isolation, "-w", top / "dist", src], top, timeout=300))
    (wheel,) = (top / "dist").glob("omnitrack-*.whl")
    venv = top / "venv"
    _ok(_run([sys.executable, "-m", "venv", "--without-pip", venv], top))
    python = venv / "bin" / "python"
    _ok(_run([*pip, "--python", python, "install", "--no-deps", wheel], top))
    purelib = _ok(
        _run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], top)
    )
    (Path(purelib.stdout.strip()) / "dev-venv.pth").write_text(
        sysconfig.get_paths()["purelib"] + "\n"
    )
    return venv


def test_the_wheel_reads_nothing_from_the_checkout(installed, elsewhere):
    probe = (
        "import omnitrack, omnitrack.builddir as b, omnitrack.project as p\n"
        "print(omnitrack.__file__, p.root(), b.build_dir(), p.checkout())"
    )
    out = _ok(_run([installed / "bin" / "python", "-c", probe], elsewhere)).stdout.split()
    package, root, build, checkout = out
    for where in (package, root, build):
        assert Path(where).is_relative_to(installed), where
    assert checkout == "None"


def test_the_wheel_runs_the_pure_python_commands(installed, bench_log, elsewhere):
    omnitrack = installed / "bin" / "omnitrack"
    _ok(_run([omnitrack, "--help"], elsewhere))
    shutil.copy(PAPER_ROBOT, elsewhere / "robot.toml")
    _ok(_run([omnitrack, "gains", "build", "robot.toml", "-o", "x.h"], elsewhere))
    _ok(_run([omnitrack, "gains", "check", "robot.toml", "x.h"], elsewhere))
    shutil.copy(bench_log / "run.lcmlog", elsewhere / "run.lcmlog")
    assert "telemetry_t" in _ok(_run([omnitrack, "log", "info", "run.lcmlog"], elsewhere)).stdout
    # theorem1 finds the log's scenario, and the robot file it names, in the wheel's copy; the
    # replay needs a build, which the wheel has not: the log's own telemetry is scored
    metrics = _run([omnitrack, "log", "metrics", "run.lcmlog", "--json", "--no-replay"], elsewhere)
    assert '"applies": true' in _ok(metrics).stdout
    refused = _run([omnitrack, "log", "metrics", "run.lcmlog"], elsewhere)
    assert refused.returncode == 2 and refused.stdout == ""
    assert refused.stderr.startswith("error: no host build replays a run at PWM period 4096")
    assert "--no-replay" in refused.stderr and len(refused.stderr.splitlines()) == 1
    assert "% of the bus" in _ok(_run([omnitrack, "can", "busload"], elsewhere)).stdout


def test_the_wheel_names_the_missing_build_in_one_line(installed, elsewhere):
    omnitrack = installed / "bin" / "omnitrack"
    probe = "import omnitrack.project as p; print(p.path('hil', 'scenarios', 'circle.toml'))"
    shipped = _ok(_run([installed / "bin" / "python", "-c", probe], elsewhere)).stdout.strip()
    for argv in (
        ["hil", "run", shipped, "--duration", "1", "--out", "d"],
        ["campaign", "run", shipped.replace("scenarios/circle", "campaigns/smoke"), "--out", "c"],
    ):
        proc = _run([omnitrack, *argv], elsewhere)
        assert proc.returncode == 2, proc.stderr
        (line,) = proc.stderr.strip().splitlines()
        assert line.startswith("error: no ") and "make" in line and "--build-dir" in line
