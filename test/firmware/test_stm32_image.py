"""The STM32F405 image (build/firmware/stm32f405/): where its vector table, stack pointer and
reset vector sit, its handlers, its register header's checked offsets, and its flash, RAM and
worst-case stack against the budgets of mk/firmware.mk (firmware/boards/stm32f405/README.md)."""

import json
import re
import struct
import subprocess
import sys

import pytest

from fw_testlib import FW_BUILD, ROOT
from test_fw_tables_and_arm import FLOAT_HELPER

OUT = FW_BUILD / "stm32f405"
ELF = OUT / "omnitrack-fw.elf"
BOARD = ROOT / "firmware" / "boards" / "stm32f405"
FLASH = range(0x08000000, 0x08000000 + 1024 * 1024)
SRAM = range(0x20000000, 0x20000000 + 128 * 1024)
CCM = range(0x10000000, 0x10000000 + 64 * 1024)


def run(*cmd):
    return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout


@pytest.fixture(scope="module")
def symbols():
    assert ELF.exists(), f"{ELF} is not built (run `make firmware`)"
    out = {}
    for line in run("arm-none-eabi-nm", str(ELF)).splitlines():
        parts = line.split()
        if len(parts) == 3:
            out[parts[2]] = int(parts[0], 16)
    return out


def section_addresses():
    out = {}
    for line in run("arm-none-eabi-readelf", "-SW", str(ELF)).splitlines():
        m = re.match(r"\s*\[\s*\d+\]\s+(\S+)\s+\S+\s+([0-9a-f]{8})\s+[0-9a-f]+\s+([0-9a-f]+)", line)
        if m:
            out[m.group(1)] = (int(m.group(2), 16), int(m.group(3), 16))
    return out


def vectors(n):
    data = (OUT / "omnitrack-fw.bin").read_bytes()
    return struct.unpack_from(f"<{n}I", data, 0)


def test_all_artifacts_are_written():
    for suffix in (".elf", ".bin", ".hex", ".map"):
        path = OUT / f"omnitrack-fw{suffix}"
        assert path.exists() and path.stat().st_size > 0, path
    assert json.loads((OUT / "board.json").read_text()) == {
        "board": "stm32f405",
        "pwm_period_counts": 8400,
    }


def test_vector_table_sits_at_the_start_of_flash(symbols):
    sec = section_addresses()
    assert sec[".isr_vector"][0] == 0x08000000
    assert symbols["ot_stm32_vectors"] == 0x08000000
    assert sec[".isr_vector"][1] == 4 * (16 + 82)
    # The .hex starts with the extended linear address of the flash, then offset 0.
    lines = (OUT / "omnitrack-fw.hex").read_text().split()
    assert lines[0] == ":020000040800F2"
    assert lines[1][3:7] == "0000"


def test_initial_stack_pointer_lies_in_ram_and_the_reset_vector_in_flash(symbols):
    sp, reset = vectors(2)
    assert (sp in SRAM or sp in CCM or sp == CCM.stop or sp == SRAM.stop) and sp % 8 == 0, hex(sp)
    assert sp == symbols["_estack"]
    assert reset & 1 == 1, "the reset vector must be a Thumb address"
    assert (reset & ~1) in FLASH
    assert reset & ~1 == symbols["Reset_Handler"] & ~1


def test_handlers_are_in_their_slots(symbols):
    v = vectors(16 + 82)
    named = {
        3: "HardFault_Handler",
        4: "MemManage_Handler",
        5: "BusFault_Handler",
        6: "UsageFault_Handler",
        15: "SysTick_Handler",
        16 + 19: "CAN1_TX_IRQHandler",
        16 + 20: "CAN1_RX0_IRQHandler",
        16 + 38: "USART2_IRQHandler",
    }
    for slot, name in named.items():
        assert v[slot] == symbols[name] | 1, name
    for slot in sorted(set(range(16, 16 + 82)) - set(named)):
        assert v[slot] == symbols["Default_Handler"] | 1, slot


def test_hot_state_and_stack_are_in_the_ccm(symbols):
    sec = section_addresses()
    assert sec[".stack"][0] == CCM.start
    assert symbols["g_loop"] in CCM
    assert symbols["_sccm_bss"] <= symbols["g_loop"] < symbols["_eccm_bss"]
    assert sec[".data"][0] in SRAM and sec[".bss"][0] in SRAM


def test_image_has_no_heap_and_no_floating_point(symbols):
    assert [s for s in symbols if FLOAT_HELPER.match(s)] == []
    for name in ("malloc", "free", "_sbrk", "sbrk", "_malloc_r", "__aeabi_fadd", "__aeabi_dadd"):
        assert name not in symbols, name
    words = re.compile(r"\b(float|double|malloc|calloc|realloc|free)\b")
    for folder in (BOARD, ROOT / "firmware" / "links" / "stm32-can"):
        for src in folder.glob("*.[ch]"):
            code = re.sub(r"/\*.*?\*/|//[^\n]*", "", src.read_text(), flags=re.S)
            assert not words.search(code), src


def test_every_register_offset_is_asserted():
    text = (BOARD / "stm32f405_regs.h").read_text()
    structs = re.findall(r"typedef struct \{(.*?)\} (stm_\w+_t);", text, flags=re.S)
    assert len(structs) >= 9
    asserted = set(re.findall(r"STM_AT\((stm_\w+_t), (\w+), 0x[0-9A-Fa-f]+u\);", text))
    for body, name in structs:
        fields = re.findall(r"^\s*(?:REG32|volatile uint8_t)\s+(\w+)", body, flags=re.M)
        for field in fields:
            if not field.startswith("rsv"):
                assert (name, field) in asserted, f"{name}.{field} has no offset assertion"


def budgets():
    mk = (ROOT / "mk" / "firmware.mk").read_text()
    return {
        k: int(re.search(rf"FW_STM32_BUDGET_{k.upper()}\s*:=\s*(\d+)", mk).group(1))
        for k in ("flash", "ram", "stack")
    }


def test_flash_ram_and_stack_are_within_budget(tmp_path):
    b = budgets()
    out = tmp_path / "size.json"
    res = subprocess.run(
        [
            sys.executable,
            str(BOARD / "image_size.py"),
            str(ELF),
            "--obj",
            str(OUT / "obj"),
            "--flash-budget",
            str(b["flash"]),
            "--ram-budget",
            str(b["ram"]),
            "--stack-budget",
            str(b["stack"]),
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    got = json.loads(out.read_text())
    assert 0 < got["flash"] <= b["flash"]
    assert 0 < got["ram"] <= b["ram"]
    # The law's tick goes deep (odometry, trajectory, control law); a figure this small would
    # mean the call graph was not walked.
    assert 300 < got["levels"]["SysTick_Handler"] and got["stack"] <= b["stack"]
    assert got["stack"] < 8192, "within the stack the linker script reserves"


def test_stack_analysis_fails_over_budget():
    res = subprocess.run(
        [
            sys.executable,
            str(BOARD / "image_size.py"),
            str(ELF),
            "--obj",
            str(OUT / "obj"),
            "--flash-budget",
            "1000000",
            "--ram-budget",
            "1000000",
            "--stack-budget",
            "64",
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 1 and "OVER BUDGET" in res.stdout


def test_the_sram_variant_links_the_same_objects_with_the_stack_in_sram(tmp_path):
    # stm32f405_sram.ld, for a machine that models no CCM, keeps every section but moves HOT.
    image = tmp_path / "sram.elf"
    objs = sorted(str(p) for p in (OUT / "obj").rglob("*.o"))
    subprocess.run(
        [
            "arm-none-eabi-gcc",
            "-mcpu=cortex-m4",
            "-mthumb",
            "-mfloat-abi=soft",
            "-nostartfiles",
            "--specs=nano.specs",
            "-Wl,--gc-sections",
            "-Wl,--no-warn-rwx-segments",
            f"-L{BOARD}",
            "-T",
            str(BOARD / "stm32f405_sram.ld"),
            "-o",
            str(image),
            *objs,
            "-lc",
            "-lgcc",
        ],
        check=True,
    )
    nm = dict(
        (p[2], int(p[0], 16))
        for p in (line.split() for line in run("arm-none-eabi-nm", str(image)).splitlines())
        if len(p) == 3
    )
    assert nm["_estack"] in SRAM and nm["g_loop"] in SRAM
    assert nm["ot_stm32_vectors"] == 0x08000000
