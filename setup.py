"""The wheel carries what the pure-Python commands read, in omnitrack/_data (omnitrack.project):
the project's plant sets, scenarios, campaigns and robot files, and the part of a build they
need, generated here as make generates it into build/: the protocol constants, the LCM types
(lcm-gen, from the lcm wheel the build requires) and the DBC. Generated code is never committed.
An editable install reads all of it from the checkout instead.
"""

import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
MSG = ROOT / "hil" / "msg"
DATA = Path("omnitrack", "_data")
COPIED = ("hil/plants.toml", "hil/msg/run.toml", "hil/msg/protocol.toml", "hil/scenarios/*.toml", "hil/campaigns/*.toml", "gains/*.toml")


def lcm_gen() -> str:
    import lcm  # the build requirement; its wheel keeps lcm-gen in site-packages/bin

    return str(Path(lcm.__file__).resolve().parent.parent / "bin" / "lcm-gen")


def write_data(out: Path) -> None:
    shutil.rmtree(out, ignore_errors=True)
    for pattern in COPIED:
        for src in sorted(ROOT.glob(pattern)):
            dst = out / src.relative_to(ROOT)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
    build = out / "build"
    # the run interface completes the DBC and the *.lcm.in structs, as make does
    generated = build / "gen" / "msg"
    templates = sorted(MSG.glob("*.lcm.in"))
    lcm_args = []
    for t in templates:
        lcm_args += ["--lcm", str(t), str(generated / t.name.removesuffix(".in"))]
    subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "gen_run_fields.py"), str(MSG / "run.toml")]
        + ["--dbc", str(MSG / "omnitrack.dbc"), str(generated / "omnitrack.dbc")]
        + lcm_args,
        check=True,
    )
    (build / "gen" / "can").mkdir(parents=True)
    shutil.copyfile(generated / "omnitrack.dbc", build / "gen" / "can" / "omnitrack.dbc")
    protocol = build / "gen" / "python" / "omnitrack_protocol.py"
    generator = ROOT / "scripts" / "gen_protocol.py"
    subprocess.run(
        [sys.executable, str(generator), str(MSG / "protocol.toml"), "--python", str(protocol)],
        check=True,
    )
    lcm_out = build / "lcm" / "python"
    lcm_out.mkdir(parents=True)
    messages = [str(p) for p in sorted(MSG.glob("*.lcm")) + sorted(generated.glob("*.lcm"))]
    subprocess.run(
        [lcm_gen(), "--python", "--ppath", str(lcm_out), "--package-prefix", "omnitrack_lcm"]
        + messages,
        check=True,
    )


class BuildWithData(build_py):
    def run(self):
        super().run()
        if not self.editable_mode:
            write_data(Path(self.build_lib) / DATA)


# build/wheel: setuptools' own output, apart from what make writes into build/
setup(cmdclass={"build_py": BuildWithData}, options={"build": {"build_base": "build/wheel"}})
