"""`omnitrack log` on bad input: one-line errors, non-zero exits, no traceback; truncation
warned."""

import pytest

from log_support import omnitrack, write_log

COMMANDS = [["info"], ["metrics"], ["export", "-o", "{out}"], ["plot", "-o", "{out}/p.png"]]


def _run(cmd, log, tmp_path):
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    args = [a.format(out=out) for a in cmd]
    return omnitrack("log", args[0], log, *args[1:])


def _one_line_error(proc, text):
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode != 0
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    assert text in lines[0]


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: c[0])
def test_not_an_lcm_log(cmd, tmp_path):
    bad = tmp_path / "garbage.lcmlog"
    bad.write_bytes(b"this is a text file, not a log\n" * 50)
    _one_line_error(_run(cmd, bad, tmp_path), "not an LCM log")


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: c[0])
def test_empty_log(cmd, tmp_path):
    bad = tmp_path / "empty.lcmlog"
    bad.write_bytes(b"")
    _one_line_error(_run(cmd, bad, tmp_path), "empty")


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: c[0])
def test_missing_file(cmd, tmp_path):
    _one_line_error(_run(cmd, tmp_path / "nowhere.lcmlog", tmp_path), "no such file")


def test_sync_word_but_no_complete_event(tmp_path):
    bad = tmp_path / "stub.lcmlog"
    bad.write_bytes(bytes.fromhex("EDA1DA01") + b"\x00" * 5)
    _one_line_error(omnitrack("log", "info", bad), "no complete event")


def test_truncated_log_reports_what_it_read(tmp_path):
    log = write_log(tmp_path / "full.lcmlog", steps=300)
    data = log.read_bytes()
    cut = tmp_path / "cut.lcmlog"
    cut.write_bytes(data[: len(data) * 2 // 3 + 17])
    proc = omnitrack("log", "info", "--json", cut)
    assert proc.returncode == 3
    warning = proc.stderr.strip().splitlines()
    assert len(warning) == 1 and warning[0].startswith("warning: ") and "at byte" in warning[0]
    offset = int(warning[0].split("at byte ")[1].split()[0])
    assert 0 < offset < len(data) * 2 // 3 + 17
    import json

    info = json.loads(proc.stdout)
    assert info["truncated_at"] == offset
    counts = {c["channel"]: c["count"] for c in info["channels"]}
    assert 190 <= counts["R_TELEMETRY"] <= 210  # two thirds of 300 steps were read
    for cmd in (["export", "-o", str(tmp_path / "exp")], ["plot", "-o", str(tmp_path / "p.png")]):
        proc = omnitrack("log", cmd[0], cut, *cmd[1:])
        assert proc.returncode == 3 and f"at byte {offset}" in proc.stderr


def test_unknown_type_listed_in_info_and_skipped_in_export(tmp_path):
    log = write_log(tmp_path / "u.lcmlog", steps=50, unknown=True)
    proc = omnitrack("log", "info", log)
    assert proc.returncode == 0
    line = next(ln for ln in proc.stdout.splitlines() if "R_MYSTERY" in ln)
    assert "unknown" in line
    proc = omnitrack("log", "export", log, "-o", tmp_path / "exp")
    assert proc.returncode == 0
    assert "R_MYSTERY has an unknown type; skipped" in proc.stderr
    assert sorted(p.name for p in (tmp_path / "exp").iterdir()) == [
        "R_PLANT.csv",
        "R_SENSORS.csv",
        "R_TELEMETRY.csv",
    ]


def test_bad_plot_extension(synthetic_log, tmp_path):
    _one_line_error(
        omnitrack("log", "plot", synthetic_log, "-o", tmp_path / "p.jpg"), ".png or .svg"
    )
