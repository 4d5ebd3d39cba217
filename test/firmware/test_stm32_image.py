"""The STM32F405 image (build/firmware/stm32f405/): where its vector table, stack pointer and
reset vector sit, its handlers, its register header's checked offsets, and its flash, RAM and
worst-case stack against the budgets of its board.toml (firmware/boards/stm32f405/README.md);
and that the processor-in-the-loop image (build/firmware/stm32f405-pil/) differs from it only in
the board's io."""

import json
import re
import struct
import subprocess
import sys
import tomllib
from pathlib import Path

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


def section_addresses(elf=ELF):
    out = {}
    for line in run("arm-none-eabi-readelf", "-SW", str(elf)).splitlines():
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
    assert (sp in SRAM or sp == SRAM.stop) and sp % 8 == 0, hex(sp)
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


def test_the_stack_sits_at_the_bottom_of_sram_with_the_state_above_it(symbols):
    sec = section_addresses()
    # An overflow runs below 0x20000000, into reserved space, and faults at once.
    assert sec[".stack"][0] == SRAM.start and symbols["_estack"] == SRAM.start + 8192
    assert symbols["g_loop"] in SRAM and symbols["g_loop"] >= symbols["_estack"]
    assert sec[".data"][0] in SRAM and sec[".bss"][0] in SRAM
    # Nothing in the CCM, which QEMU's model lacks: the PIL image has this very layout.
    assert not [n for n, (addr, size) in sec.items() if addr in CCM and size]


def test_image_has_no_heap_and_no_floating_point(symbols):
    assert [s for s in symbols if FLOAT_HELPER.match(s)] == []
    for name in ("malloc", "free", "_sbrk", "sbrk", "_malloc_r", "__aeabi_fadd", "__aeabi_dadd"):
        assert name not in symbols, name
    words = re.compile(r"\b(float|double|malloc|calloc|realloc|free)\b")
    for folder in (BOARD, ROOT / "firmware" / "links" / "stm32-can"):
        for src in folder.rglob("*.[ch]"):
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
    # the board's own declaration, which `make size` reads too
    with open(BOARD / "board.toml", "rb") as f:
        size = tomllib.load(f)["size"]
    return {k: size[k] for k in ("flash", "ram", "stack")}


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


def test_the_pil_image_differs_only_in_the_boards_io():
    # The same sources build the same objects, byte for byte, but the io folder's (hw/ or pil/).
    pil = FW_BUILD / "stm32f405-pil"
    ours = {p.relative_to(OUT / "obj"): p for p in (OUT / "obj").rglob("*.o")}
    theirs = {p.relative_to(pil / "obj"): p for p in (pil / "obj").rglob("*.o")}
    io = Path("firmware", "boards", "stm32f405")
    assert set(ours) - set(theirs) == {io / "hw" / "ot_stm32_io.o"}
    assert set(theirs) - set(ours) == {io / "pil" / "ot_stm32_io.o"}
    differ = [
        str(k) for k in set(ours) & set(theirs) if ours[k].read_bytes() != theirs[k].read_bytes()
    ]
    assert differ == []
    # And the same layout: the stack, the fault record and the state at the same addresses.
    a, b = section_addresses(), section_addresses(pil / "omnitrack-fw.elf")
    for name in (".isr_vector", ".stack", ".noinit", ".data"):
        assert a[name][0] == b[name][0], name
