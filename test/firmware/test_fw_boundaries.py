"""The firmware's boundaries: one source for the shared constants, layers that include only
downward, and no floating point in the parts that run on the MCU."""

import re
import subprocess
import sys
import tomllib

import pytest

from fw_testlib import FW_BUILD, ROOT, arm_undefined
from test_fw_tables_and_arm import FLOAT_HELPER

SOURCE = ROOT / "hil" / "msg" / "protocol.toml"
GEN = ROOT / "build" / "gen"
GENERATOR = ROOT / "scripts" / "gen_protocol.py"


def tracked(*patterns):
    out = subprocess.run(
        ["git", "ls-files", *patterns], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    return [ROOT / p for p in out.split()]


def source_constants():
    """NAME -> value as the generated code must spell it (status bits as masks)."""
    doc = tomllib.loads(SOURCE.read_text())
    out = {}
    for section, table in doc.items():
        for key, value in table.items():
            if section == "status":
                out[f"STATUS_{key.upper()}"] = 1 << value
            elif section == "status_masks":
                out[f"STATUS_{key.upper()}"] = sum(1 << doc["status"][b] for b in value)
            else:
                out[f"{section}_{key}".upper()] = value
    return out


def test_generated_code_is_what_the_source_gives(tmp_path):
    subprocess.run(
        [
            sys.executable,
            str(GENERATOR),
            str(SOURCE),
            "--c",
            str(tmp_path / "p.h"),
            "--python",
            str(tmp_path / "p.py"),
        ],
        check=True,
    )
    assert (GEN / "include" / "ot_protocol.h").read_text() == (tmp_path / "p.h").read_text()
    assert (GEN / "python" / "omnitrack_protocol.py").read_text() == (tmp_path / "p.py").read_text()
    c_defs = dict(re.findall(r"#define OT_(\w+) \(?(-?\w+)\)?", (tmp_path / "p.h").read_text()))
    py_defs = {}
    exec((tmp_path / "p.py").read_text(), py_defs)
    for name, value in source_constants().items():
        if isinstance(value, str):  # [env]: an environment variable's name
            assert f'#define OT_{name} "{value}"' in (tmp_path / "p.h").read_text(), name
        else:
            assert int(c_defs[name].rstrip("u"), 0) == value, name
        assert py_defs[name] == value, name


def test_no_hand_written_copy_of_a_shared_constant():
    names = source_constants()
    files = [
        p
        for p in tracked("*.c", "*.h", "*.cpp", "*.hpp", "*.py", "*.mk", "Makefile")
        if p.name not in ("gen_protocol.py",) and p != SOURCE
    ]
    assert len(files) > 50, "the search would be vacuous"
    c_def = re.compile(r"^\s*#\s*define\s+OT_(" + "|".join(names) + r")\b", re.M)
    py_def = re.compile(r"^\s*(" + "|".join(names) + r")\s*[:=]", re.M)
    found = []
    for path in files:
        text = path.read_text(errors="replace")
        found += [f"{path.relative_to(ROOT)}: {m.group(0).strip()}" for m in c_def.finditer(text)]
        if path.suffix == ".py":
            found += [
                f"{path.relative_to(ROOT)}: {m.group(0).strip()}" for m in py_def.finditer(text)
            ]
    # the names of environment variables, spelled as strings by no source but the tests (which
    # set them from outside, as a user would)
    for value in (v for v in names.values() if isinstance(v, str)):
        for path in files:
            if "test" not in path.relative_to(ROOT).parts and f'"{value}"' in path.read_text():
                found.append(f'{path.relative_to(ROOT)}: "{value}"')
    assert found == [], "defined outside hil/msg/protocol.toml:\n" + "\n".join(found)


def test_the_pattern_finds_a_copy(tmp_path):
    # The search above must be able to fail.
    names = source_constants()
    c_def = re.compile(r"^\s*#\s*define\s+OT_(" + "|".join(names) + r")\b", re.M)
    assert c_def.search("#define OT_PATH_MAX_SEGMENTS 32u\n")
    assert not c_def.search("#define OT_PATH_MAX_SEGMENTS_X 32u\n")


def test_message_comments_and_docs_state_the_source_values():
    c = source_constants()
    run = (ROOT / "build" / "gen" / "msg" / "run_control_t.lcm").read_text()
    assert f"// {c['CMD_RUN']} = configure/start, {c['CMD_STOP']} = stop" in run
    assert (
        f"// {c['TRAJ_ROSE']} rose, {c['TRAJ_ASTROID']} astroid, {c['TRAJ_CIRCLE']} circle, "
        f"{c['TRAJ_PATH']} waypoints"
    ) in run
    path = (ROOT / "hil" / "msg" / "path_t.lcm").read_text()
    assert f"(>= {c['PATH_MIN_DURATION_US']})" in path
    assert f"// 1..{c['PATH_MAX_SEGMENTS']}" in path
    assert f"[n_segments][{c['PATH_COEFFS']}]" in path
    docs = (ROOT / "docs" / "interfaces.md").read_text()
    stated = {int(v) for v in re.findall(r"At most (\d+) segments", docs)}
    assert stated == {c["PATH_MAX_SEGMENTS"]}


def test_generator_refuses_bad_sources(tmp_path):
    cases = {
        "not toml": "[cmd\n",
        "beyond int32": "[cmd]\nrun = -2147483649\n",
        "bit out of range": "[status]\nx = 32\n",
        "mask of unknown bit": '[status]\na = 1\n[status_masks]\nm = ["b"]\n',
        "float": "[path]\nmax_segments = 3.5\n",
    }
    for why, text in cases.items():
        src = tmp_path / "p.toml"
        src.write_text(text)
        out = tmp_path / "out.h"
        res = subprocess.run(
            [sys.executable, str(GENERATOR), str(src), "--c", str(out)],
            capture_output=True,
            text=True,
        )
        assert res.returncode == 2, why
        assert res.stderr.count("\n") == 1 and res.stderr.startswith("error: "), why
        assert not out.exists(), why


# Which firmware folders may include which: each layer only downward (firmware/README.md).
LAYERS = {
    "core": {"core", "gen"},
    "app": {"core", "gen", "include", "app", "boards/common"},
    "boards/common": {"core", "gen", "include", "boards/common"},
    "proto": {"core", "gen", "include", "app", "boards/common", "proto"},
    "can": {"core", "gen", "include", "can", "cangen"},
    # ot_board_posix.c: only the board's own; ot_run_options.[ch], the options every process
    # on the board shares, configure the loop (proto) and the supervisor (app)
    "boards/posix": {
        "core",
        "gen",
        "include",
        "board-config",
        "proto",
        "app",
        "boards/common",
        "boards/posix",
    },
    "links/lcm": {
        "core",
        "gen",
        "include",
        "proto",
        "app",
        "boards/common",
        "boards/posix",
        "links/lcm",
        "lcm",
    },
    "links/can": {
        "core",
        "gen",
        "include",
        "proto",
        "app",
        "boards/common",
        "boards/posix",
        "can",
        "links/can",
    },
    "boards/stm32f405": {"core", "gen", "include", "board-config", "boards/stm32f405"},
    "links/stm32-can": {
        "core",
        "gen",
        "include",
        "proto",
        "app",
        "boards/common",
        "boards/stm32f405",
        "can",
        "links/stm32-can",
    },
}


# Files held to less than their folder: the posix board's own code reaches no loop.
BOARD_ONLY = {"core", "gen", "include", "board-config", "boards/posix"}
FILE_LAYERS = {
    "boards/posix/ot_board_posix.c": BOARD_ONLY,
    "boards/posix/ot_board_posix.h": BOARD_ONLY,
}


def header_homes():
    homes = {
        "ot_protocol.h": "gen",
        "ot_board_config.h": "board-config",
        "ot_can.h": "cangen",
        "ot_lcm_check.h": "lcm",  # the generated LCM types' shape check
    }
    for h in (ROOT / "firmware").rglob("*.h"):
        homes[h.name] = str(h.parent.relative_to(ROOT / "firmware"))
    return homes


def test_firmware_layers_include_only_downward():
    homes = header_homes()
    include = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)
    checked = 0
    for layer, allowed in LAYERS.items():
        for src in (ROOT / "firmware" / layer).glob("*.[ch]"):
            within = FILE_LAYERS.get(src.relative_to(ROOT / "firmware").as_posix(), allowed)
            for name in include.findall(src.read_text()):
                home = homes.get(name, "lcm" if name.startswith("omnitrack_") else None)
                if name == "OT_GAINS_HEADER" or name.endswith("_gains.h"):
                    continue
                assert home in within, f"{src.relative_to(ROOT)} includes {name} from {home}"
                checked += 1
    assert checked > 30


PORTABLE = ("core", "app", "proto", "boards/common", "can")


def test_portable_firmware_has_no_floating_point_or_heap():
    words = re.compile(r"\b(float|double|malloc|calloc|realloc|free)\b")
    for part in PORTABLE:
        for src in (ROOT / "firmware" / part).glob("*.[ch]"):
            code = re.sub(r"/\*.*?\*/|//[^\n]*", "", src.read_text(), flags=re.S)
            assert not words.search(code), f"{src.relative_to(ROOT)}: {words.search(code).group(0)}"


@pytest.mark.parametrize("cpu", ["cortex-m4", "cortex-m0plus"])
def test_arm_application_and_protocol_reference_no_float_helper(cpu):
    undefined = arm_undefined(FW_BUILD / cpu / "libotapp.a")
    assert "ot_board_bridges_write" in undefined and "ot_link_send_bridges" in undefined
    assert [s for s in undefined if FLOAT_HELPER.match(s)] == []


CAN_ENTRY_POINTS = (
    "ot_can_codec_init",
    "ot_can_decode",
    "ot_can_encode_bridges",
    "ot_can_encode_telemetry",
    "ot_can_encode_heartbeat",
    "ot_slcan_init",
    "ot_slcan_feed",
    "ot_slcan_format",
)


@pytest.mark.parametrize("cpu", ["cortex-m4", "cortex-m0plus"])
def test_arm_can_codec_links_without_floating_point(cpu, tmp_path):
    # cantools emits an is_in_phys_range(double) per signal whatever its options; the firmware
    # calls none, and the linker drops them. What counts is the linked image, so link one.
    lib = FW_BUILD / cpu / "libotcan.a"
    assert lib.exists(), f"{lib} is not built"
    image = tmp_path / "can.elf"
    entry = [f"-Wl,-u,{name}" for name in CAN_ENTRY_POINTS]
    subprocess.run(
        [
            "arm-none-eabi-gcc",
            f"-mcpu={cpu}",
            "-mthumb",
            "-mfloat-abi=soft",
            "-nostartfiles",
            "-Wl,--gc-sections",
            "-Wl,-e,ot_can_decode",
            *entry,
            "-o",
            str(image),
            str(lib),
            "-lc",
            "-lgcc",
        ],
        check=True,
        capture_output=True,
    )
    symbols = subprocess.run(
        ["arm-none-eabi-nm", str(image)], capture_output=True, text=True, check=True
    ).stdout.split()
    assert "ot_can_decode" in symbols and "ot_slcan_feed" in symbols
    assert [s for s in symbols if FLOAT_HELPER.match(s)] == []
    assert not any(s.endswith("_is_in_phys_range") for s in symbols)
