"""A port is declared in its folder: scripts/gen_ports.py turns firmware/boards/*/board.toml and
firmware/links/*/link.toml into the make fragment that mk/firmware.mk's one image template reads.
A board added as one folder, with no edit anywhere else, builds and runs as the board it was
copied from; a bad declaration is refused in one line, and nothing is written."""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from fw_testlib import BUILD, FW_BUILD, ROOT
from omnitrack import builddir
from omnitrack.errors import InputError
from omnitrack.hil import mcu_target
from omnitrack.hil.board import qemu_board
from omnitrack.hil.variants import GENERATED

GENERATOR = ROOT / "scripts" / "gen_ports.py"
# What make reads to build a port; the generated code is the main build's (as a design's build
# tree takes it, host/omnitrack/hil/variants.py).
TREE = ("Makefile", "mk", "scripts", "firmware", "gains", "hil/msg")
NEW = "posix2"


def copy_tree(dest: Path, parts=TREE) -> Path:
    for part in parts:
        src = ROOT / part
        if src.is_dir():
            shutil.copytree(src, dest / part, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            (dest / part).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / part)
    return dest


def add_board(tree: Path, name: str = NEW, like: str = "posix") -> Path:
    """The board `like`, copied under a new name: its folder and its own name in board.toml."""
    folder = tree / "firmware" / "boards" / name
    shutil.copytree(tree / "firmware" / "boards" / like, folder)
    toml = folder / "board.toml"
    text = toml.read_text()
    assert f'name = "{like}"' in text
    toml.write_text(text.replace(f'name = "{like}"', f'name = "{name}"'))
    return folder


def make(tree: Path, *goals: str, timeout=300):
    old = []
    for parts in GENERATED:
        generated = BUILD.joinpath(*parts)
        assert generated.exists(), f"{generated} is not built (run `make`)"
        old += ["-o", str(generated)]
    return subprocess.run(
        [
            "make",
            "-C",
            str(tree),
            "--no-print-directory",
            f"-j{max(1, len(os.sched_getaffinity(0)))}",
            f"BUILD={tree / 'build'}",
            f"GEN={BUILD / 'gen'}",
            f"LCM_OUT={BUILD / 'lcm'}",
            "DEPS_DONE=1",
            f"PY={sys.executable}",
            *old,
            *goals,
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def run(firmware: Path, out: Path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "omnitrack",
            "hil",
            "run",
            str(ROOT / "hil" / "scenarios" / "circle.toml"),
            "--duration",
            "0.5",
            "--firmware",
            str(firmware),
            "--out",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr


def test_a_board_added_as_one_folder_builds_and_runs_as_the_one_it_copies(tmp_path):
    tree = copy_tree(tmp_path / "tree")
    add_board(tree)
    exe = tree / "build" / "firmware" / NEW / "omnitrack-fw"
    proc = make(tree, str(exe))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert exe.is_file() and os.access(exe, os.X_OK)
    # every image of the board it copies, under the new board's folder names
    ports = json.loads((tree / "build" / "mk" / "ports.json").read_text())["ports"]
    ours = json.loads((BUILD / "mk" / "ports.json").read_text())["ports"]
    assert {f.replace("posix", NEW, 1) for f in ours if ours[f]["board"] == "posix"} == {
        f for f in ports if ports[f]["board"] == NEW
    }
    assert json.loads((exe.parent / "board.json").read_text())["board"] == NEW
    # the same bridge commands, step by step, as the posix board's executable
    posix = FW_BUILD / "posix" / "omnitrack-fw"
    run(posix, tmp_path / "runs" / "posix" / "circle")
    run(exe, tmp_path / "runs" / NEW / "circle")
    cmp = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "compare_runs.py"),
            str(tmp_path / "runs" / "posix"),
            str(tmp_path / "runs" / NEW),
        ],
        capture_output=True,
        text=True,
    )
    assert cmp.returncode == 0, cmp.stdout + cmp.stderr


def test_the_fragment_is_written_again_when_a_declaration_changes(tmp_path):
    tree = copy_tree(tmp_path / "tree")
    fragment = tree / "build" / "mk" / "ports.mk"
    proc = make(tree, str(fragment))
    assert proc.returncode == 0, proc.stderr
    assert f"FW_BOARD_SRC_{NEW} " not in fragment.read_text()
    add_board(tree)
    proc = make(tree, str(fragment))
    assert proc.returncode == 0, proc.stderr
    assert f"FW_BOARD_SRC_{NEW} := firmware/boards/{NEW}/ot_board_posix.c" in fragment.read_text()
    shutil.rmtree(tree / "firmware" / "boards" / NEW)
    proc = make(tree, str(fragment))
    assert proc.returncode == 0, proc.stderr
    assert f"FW_BOARD_SRC_{NEW} " not in fragment.read_text()


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


POSIX = "boards/posix/board.toml"
STM32 = "boards/stm32f405/board.toml"
SIL = "links/sil/link.toml"


@pytest.mark.parametrize(
    "file, old, new, cause",
    [
        (POSIX, "[board]", "[board", "Expected"),  # not TOML
        (POSIX, 'toolchain = "host"', 'toolchain = "avr"', 'board.toolchain: "host" or "arm"'),
        (POSIX, 'toolchain = "host"', 'tool_chain = "host"', "board.tool_chain: unknown key"),
        (POSIX, "[pwm]", "[pwn]", "[pwm]: a table of period_counts"),
        (POSIX, 'name = "posix"', 'name = "posix3"', "board.name: 'posix3' is not its folder's"),
        (POSIX, '"lcm", "can", "sil"', '"lcm", "can", "sil", "usb"', "board.links: no link 'usb'"),
        (POSIX, '"lcm", "can", "sil"', '"lcm", "lcm"', "board.links: a link named twice"),
        (POSIX, '"ot_run_options.c"]', '"ot_run_option.c"]', "'ot_run_option.c' is not a .c file"),
        (POSIX, '"ot_run_options.c"]', "]", "ot_run_options.c is in the folder but not declared"),
        (POSIX, '"ot_run_options.c"]', '"../lcm/main.c"]', "is not a path inside the folder"),
        (POSIX, 'pwm_of = "stm32f405"', 'pwm_of = "stm32f407"', "pwm_of: no board 'stm32f407'"),
        (
            POSIX,
            'links = ["can", "sil"]',
            'links = ["stm32-can"]',
            "'stm32-can' is not in board.links",
        ),
        # a variant of the board's own link would take the folder of its second link's image
        (
            POSIX,
            "[variant.stm32f405-pwm]\n",
            '[variant.can]\nlinks = ["lcm"]\n[variant.x]\n',
            "the image folder 'posix-can' is also",
        ),
        (STM32, '"-fstack-usage"', '"-fstack-usage $(shell id)"', "is not one flag"),
        (STM32, 'linker_script = "stm32f405.ld"', 'linker_script = "none.ld"', "'none.ld' is not"),
        (STM32, 'variant = "hw"', 'variant = "flash"', "board.variant: 'flash' is not"),
        (STM32, "flash = 65536", "flash = 0", "size.flash: an integer 1..2^32"),
        (STM32, 'machine = "netduinoplus2"', "machine = 2", "qemu.machine:"),
        (SIL, 'needs = ["lcm-types"]', 'needs = ["zmq"]', "link.needs: 'zmq' is not one of"),
        (SIL, 'sources = ["ot_lcm_codec.c"]', 'sources = ["main.c"]', "'main.c' is not one of"),
        (SIL, "[uses.lcm]", "[uses.udp]", "uses.udp: not another link"),
    ],
)
def test_a_bad_declaration_is_refused_in_one_line(tmp_path, file, old, new, cause):
    firmware = copy_tree(tmp_path, ("firmware",)) / "firmware"
    _edit(firmware / file, old, new)
    out = tmp_path / "out" / "ports.mk"
    proc = subprocess.run(
        [
            sys.executable,
            str(GENERATOR),
            str(firmware),
            "--mk",
            str(out),
            "--json",
            str(out) + ".json",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"error: {firmware / file}: ") or proc.stderr.startswith(
        f"error: {firmware}"
    ), proc.stderr
    assert cause in proc.stderr, proc.stderr
    assert not out.exists() and not Path(str(out) + ".json").exists()
    assert "Traceback" not in proc.stderr


def test_the_qemu_target_boots_what_the_board_declares():
    with open(ROOT / "firmware" / "boards" / "stm32f405" / "board.toml", "rb") as f:
        qemu = tomllib.load(f)["qemu"]
    board = qemu_board()
    assert board.name == "stm32f405" and board.machine == qemu["machine"]
    assert mcu_target.pil_image() == FW_BUILD / f"stm32f405-{qemu['variant']}" / "omnitrack-fw.elf"
    assert mcu_target.pil_image().is_file()


@pytest.mark.parametrize(
    "text, cause",
    [
        (None, "no declaration of the firmware's ports"),
        ("[", "declaration of the ports"),
        ('{"boards": []}', "boards: must be a JSON object"),
        ('{"boards": {"a": {"qemu": null}}}', "one board with a [qemu] table, found 0"),
        ('{"boards": {"a": {"qemu": {"machine": "m"}}}}', "boards.a.qemu: a machine and an image"),
    ],
)
def test_a_bad_ports_json_is_refused(tmp_path, monkeypatch, text, cause):
    monkeypatch.setenv(builddir.ENV_VAR, str(tmp_path))
    if text is not None:
        (tmp_path / "mk").mkdir()
        (tmp_path / "mk" / "ports.json").write_text(text)
    with pytest.raises(InputError) as err:
        qemu_board()
    assert cause in str(err.value) and "\n" not in str(err.value)
