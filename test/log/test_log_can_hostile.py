"""`omnitrack log info` and `log export` (csv and mcap) on damaged CAN logs: candump, ASC and BLF
files cut, zeroed, random, or with a timestamp, a hex digit, a DLC or a size that is wrong. Each
gives one `error:` line (2: not a CAN log of its kind; 3: a BLF damaged before its first frame)
or reads the frames before the damage and warns where it is (3); none leaves a temporary file."""

import io
import os
import random
import zlib

import can
import pytest

from hostile_support import (
    blf_can_message,
    blf_container,
    blf_file,
    blf_frames,
    frames,
    no_temporaries,
    omnitrack_here,
    write_can_log,
)
from omnitrack.logs import can_readers

COMMANDS = (
    ("info",),
    ("export", "-o", "{out}/csv"),
    ("export", "--format", "mcap", "-o", "{out}/run.mcap"),
)
IDS = ("info", "csv", "mcap")


def _each_command(log, tmp_path):
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    for cmd in COMMANDS:
        status, stdout, stderr = omnitrack_here(
            "log", cmd[0], log, *(a.format(out=out) for a in cmd[1:])
        )
        assert no_temporaries(out) and (
            not (out / "csv").exists() or no_temporaries(out / "csv")
        ), os.listdir(out)
        yield cmd[0] if len(cmd) < 4 else "mcap", status, stdout, stderr


def assert_error(log, tmp_path, status, text):
    for cmd, got, _, stderr in _each_command(log, tmp_path):
        lines = stderr.strip().splitlines()
        assert got == status, (cmd, stderr)
        assert len(lines) == 1 and lines[0].startswith("error: "), (cmd, stderr)
        assert text in lines[0], (cmd, lines[0])


def assert_read_up_to(log, tmp_path, text, frames_before):
    """The frames before the damage are read, one warning names it, exit 3."""
    for cmd, got, stdout, stderr in _each_command(log, tmp_path):
        damage = [ln for ln in stderr.splitlines() if ": damaged " in ln]
        assert got == 3, (cmd, stderr)
        assert len(damage) == 1 and damage[0].startswith("warning: "), (cmd, stderr)
        assert text in damage[0] and f"read {frames_before} frames before it" in damage[0], (
            cmd,
            damage[0],
        )
        assert "error" not in stderr
        if cmd == "info":
            assert f"{frames_before} CAN frames" in stdout


def _good_lines(tmp_path, suffix):
    path = write_can_log(tmp_path / f"good{suffix}")
    return path.read_text().splitlines(keepends=True)


# candump -L: 60 frames, one a line


@pytest.mark.parametrize(
    "line, why",
    [
        ("(inf) can0 021#0000000000000000\n", "a frame time of inf s"),
        ("(1e300) can0 021#0000000000000000\n", "a frame time of 1e+300 s"),
        ("(nan) can0 021#0000000000000000\n", "a frame time of nan s"),
        ("(-5.0) can0 021#0000000000000000\n", "a frame time of -5.0 s"),
        ("(1.5) can0 021#00ZZ000000000000\n", "invalid literal"),
        ("(1.5) can0 0Z1#0000000000000000\n", "invalid literal"),
        ("(1.5) can0\n", "not enough values"),
        ("(1.5) can0 021#" + "0" * 5000 + "\n", "a line over 4096 characters"),
    ],
    ids=["inf", "1e300", "nan", "negative", "bad-hex", "bad-id", "short", "long-line"],
)
def test_candump_damaged_after_frames(tmp_path, line, why):
    lines = _good_lines(tmp_path, ".log")
    bad = tmp_path / "bad.log"
    bad.write_text("".join(lines[:30]) + line + "".join(lines[30:]))
    assert_read_up_to(bad, tmp_path, f"damaged candump log at line 31 ({why}", 30)


def test_candump_damaged_first_line_is_not_a_candump_log(tmp_path):
    bad = tmp_path / "bad.log"
    bad.write_text("(inf) can0 021#0000000000000000\n" + "".join(_good_lines(tmp_path, ".log")))
    assert_error(bad, tmp_path, 2, "not a readable candump log: line 1: a frame time of inf s")


@pytest.mark.parametrize(
    "data",
    [bytes(4096), bytes(100_000), random.Random(1).randbytes(100_000), b"\n\n\n"],
    ids=["zeroed", "zeroed-long", "random", "blank-lines"],
)
def test_candump_zeroed_or_random(tmp_path, data):
    bad = tmp_path / "bad.log"
    bad.write_bytes(data)
    for _, status, _, stderr in _each_command(bad, tmp_path):
        assert status == 2 and stderr.startswith("error: ") and stderr.count("\n") == 1, stderr


def test_candump_bit_flip_in_a_channel_name_reads_on(tmp_path):
    data = bytearray(write_can_log(tmp_path / "good.log").read_bytes())
    at = data.index(b"can0")
    data[at + 1] ^= 0x80  # 'a' -> 0xe1: no longer UTF-8
    flipped = tmp_path / "flipped.log"
    flipped.write_bytes(bytes(data))
    for cmd, status, _, stderr in _each_command(flipped, tmp_path):
        assert status == 0, (cmd, stderr)
        assert "error" not in stderr and "damaged" not in stderr


def test_candump_bad_dlc_and_odd_data_are_refused_frames(tmp_path):
    lines = _good_lines(tmp_path, ".log")
    bad = tmp_path / "bad.log"
    # 9 bytes, and 7 and a half: no frame of the DBC has either length
    odd = "(1.5) can0 021#000000000000000000\n(1.6) can0 021#000000000000000\n"
    bad.write_text("".join(lines) + odd)
    status, stdout, stderr = omnitrack_here("log", "info", bad)
    assert status == 0, stderr
    assert "62 CAN frames, 2 refused" in stdout and "2 frames not in the DBC" in stderr


# ASC


def _asc_with(tmp_path, line):
    lines = _good_lines(tmp_path, ".asc")
    first = next(i for i, ln in enumerate(lines) if " Rx " in ln)
    at = first + 30
    bad = tmp_path / "bad.asc"
    bad.write_text("".join(lines[:at]) + line + "".join(lines[at:]))
    return bad, at + 1


@pytest.mark.parametrize(
    "line, why",
    [
        ("9" * 400 + ".0 1  21  Rx   d 8 00 00 00 00 00 00 00 00\n", "a frame time of inf s"),
        (
            "1" + "0" * 300 + ".0 1  21  Rx   d 8 00 00 00 00 00 00 00 00\n",
            "a frame time of 1e+300 s",
        ),
        ("1.000 1  21  Rx   d 8 00 ZZ 00 00 00 00 00 00\n", "invalid literal"),
        ("1.000 1  21  Rx   d Q 00 00 00 00 00 00 00 00\n", "invalid literal"),
    ],
    ids=["inf", "1e300", "bad-hex", "bad-dlc"],
)
def test_asc_damaged_after_frames(tmp_path, line, why):
    bad, line_number = _asc_with(tmp_path, line)
    assert_read_up_to(bad, tmp_path, f"damaged ASC log at line {line_number} ({why}", 30)


@pytest.mark.parametrize(
    "line",
    [
        "1.000 1  21  Rx   d 99999999 00 00 00 00 00 00 00 00\n",
        "1.000 1  7FFFFF21  Rx   d 8 00 00 00 00 00 00 00 00\n",
    ],
    ids=["huge-dlc", "id-past-11-bits"],
)
def test_asc_huge_dlc_or_id_is_a_refused_frame(tmp_path, line):
    bad, _ = _asc_with(tmp_path, line)
    status, stdout, stderr = omnitrack_here("log", "info", bad)
    assert status == 0 and "61 CAN frames, 1 refused" in stdout, (stdout, stderr)


@pytest.mark.parametrize(
    "data", [bytes(4096), random.Random(2).randbytes(50_000)], ids=["zeroed", "random"]
)
def test_asc_zeroed_or_random(tmp_path, data):
    bad = tmp_path / "bad.asc"
    bad.write_bytes(data)
    for _, status, _, stderr in _each_command(bad, tmp_path):
        assert status == 2 and stderr.startswith("error: ") and stderr.count("\n") == 1, stderr


# BLF


def test_blf_built_here_reads():
    # the objects that hostile_support builds are those python-can reads
    read = list(can.BLFReader(io.BytesIO(blf_file(blf_container(blf_frames(5))))))
    assert [m.arbitration_id for m in read] == [m.arbitration_id for m in frames(5)[:5]]


@pytest.mark.parametrize(
    "data, text",
    [
        (bytes(4096), "not a BLF file"),
        (random.Random(3).randbytes(4096), "not a BLF file"),
        (b"LOGX" + bytes(200), "not a BLF file"),
    ],
    ids=["zeroed", "random", "signature"],
)
def test_blf_that_is_no_blf(tmp_path, data, text):
    bad = tmp_path / "bad.blf"
    bad.write_bytes(data)
    assert_error(bad, tmp_path, 2, text)


def _blf_cases():
    good = blf_container(blf_frames(5))
    zero_inner = blf_container(blf_can_message(0x21, bytes(8), 0, size=0))
    bomb = blf_container(b"", method=2, packed=zlib.compress(bytes(can_readers.MAX_OBJECT + 1)))
    packed = zlib.compress(blf_frames(5))
    broken = blf_container(blf_frames(5), method=2, packed=packed[:10] + bytes(20) + packed[30:])
    return {
        "empty-header": (b"LOGG", "the file ends inside the BLF header"),
        "huge-header": (b"LOGG\xff\xff\xff\xff" + bytes(200), "a header size of 4294967295"),
        "zero-object": (blf_file() + b"LOBJ" + bytes(12), "a size of 0 bytes"),
        "zero-inner-object": (blf_file(zero_inner), "an inner object of 0 bytes"),
        "bomb": (blf_file(bomb), "inflates past"),
        "zlib": (blf_file(broken), "does not inflate"),
        "method": (blf_file(blf_container(blf_frames(5), method=7)), "compression method 7"),
        "cut": (blf_file(good)[:200], "the file ends inside it"),
        "header-version": (
            blf_file(blf_container(blf_frames(5).replace(b"LOBJ\x20\0\x01", b"LOBJ\x20\0\x09", 1))),
            "header version 9",
        ),
    }


@pytest.mark.parametrize("case", list(_blf_cases()))
def test_blf_damaged_before_its_first_frame(tmp_path, case):
    data, why = _blf_cases()[case]
    bad = tmp_path / "bad.blf"
    bad.write_bytes(data)
    assert_error(bad, tmp_path, 3, why)


@pytest.mark.parametrize("case", ["zero-object", "zero-inner-object", "bomb", "zlib", "cut"])
def test_blf_damaged_after_frames(tmp_path, case):
    data, why = _blf_cases()[case]
    bad = tmp_path / "bad.blf"
    # a sound container first, then the damaged one
    bad.write_bytes(blf_file(blf_container(blf_frames(5))) + data[144:])
    assert_read_up_to(bad, tmp_path, why, 5)


def test_blf_of_python_can_cut_anywhere_reads_up_to_the_cut(tmp_path):
    good = write_can_log(tmp_path / "good.blf", max_container_size=512).read_bytes()
    for cut in range(150, len(good), max(1, len(good) // 23)):
        bad = tmp_path / "cut.blf"
        bad.write_bytes(good[:cut])
        for cmd, status, _, stderr in _each_command(bad, tmp_path):
            assert status in (0, 3), (cut, cmd, stderr)
            assert "Traceback" not in stderr and "internal error" not in stderr


def test_empty_and_missing_can_logs(tmp_path):
    for suffix in (".log", ".asc", ".blf"):
        empty = tmp_path / f"empty{suffix}"
        empty.write_bytes(b"")
        assert_error(empty, tmp_path, 2, "empty")
        assert_error(tmp_path / f"missing{suffix}", tmp_path, 2, "no such file")
