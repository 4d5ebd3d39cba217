"""Generated tables match their generator, and the Cortex-M builds of the core are float-free."""

import re
import subprocess
import sys

import pytest

from fw_testlib import FW_BUILD, ROOT, arm_undefined

CORE = ROOT / "firmware" / "core"

# Every floating-point helper of the ARM EABI and of libgcc's soft-float library.
FLOAT_HELPER = re.compile(
    r"^(__aeabi_[fd]\w*"
    r"|__aeabi_[il]2[fd]|__aeabi_ui2[fd]|__aeabi_ul2[fd]"
    r"|__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|unord|pow[i]?)[sdtx]f[23]"
    r"|__(extend|trunc)[sdtx]f[sdtx]f2"
    r"|__fix(uns)?[sdtx]f[sdt]i|__float(un)?[sdt]i[sdtx]f"
    r"|__(fixuns|fix)[sdtx]fdi|__floatdi[sdtx]f"
    r"|sqrtf?|sinf?|cosf?|atan2f?|fabsf?|floorf?|ceilf?|roundf?|lroundf?|llroundf?|fmodf?|ldexpf?)$"
)


def test_trig_tables_are_what_the_generator_writes():
    fresh = subprocess.run(
        [sys.executable, str(CORE / "gen_trig_tables.py")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert (CORE / "ot_trig_tables.c").read_text() == fresh


def test_the_float_pattern_catches_float_helpers():
    # The check below would pass vacuously if the pattern matched nothing.
    for name in (
        "__aeabi_fadd",
        "__aeabi_dmul",
        "__aeabi_i2d",
        "__aeabi_f2iz",
        "__addsf3",
        "__muldf3",
        "__floatsisf",
        "__fixdfsi",
        "__extendsfdf2",
        "__truncdfsf2",
        "__floatunsidf",
        "sqrtf",
    ):
        assert FLOAT_HELPER.match(name), name
    for name in (
        "__aeabi_lmul",
        "__aeabi_ldivmod",
        "__aeabi_uidivmod",
        "__aeabi_llsl",
        "memcpy",
        "ot_wrap_q28",
    ):
        assert not FLOAT_HELPER.match(name), name


@pytest.mark.parametrize("cpu", ["cortex-m4", "cortex-m0plus"])
def test_arm_core_references_no_float_helper(cpu):
    lib = FW_BUILD / cpu / "libotcore.a"
    undefined = sorted(arm_undefined(lib))
    assert undefined, "nm listed no undefined symbols at all: the check would be vacuous"
    assert (
        "__aeabi_lmul" in undefined or cpu == "cortex-m4"
    )  # M0+ has no 64-bit multiply: helpers are seen
    floats = [s for s in undefined if FLOAT_HELPER.match(s)]
    assert floats == [], f"{cpu} core references floating-point helpers: {floats}"
    # Compiled for the soft-float ABI, so any float arithmetic would have become a helper call.
    attrs = subprocess.run(
        ["arm-none-eabi-readelf", "-A", str(lib)], capture_output=True, text=True
    ).stdout
    assert "Tag_ABI_VFP_args" not in attrs or "VFP registers" not in attrs
