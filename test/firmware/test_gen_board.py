"""scripts/gen_board.py, which turns a board's board.toml into its C constants and the
board.json beside its firmware: every shipped board generates, and a misspelt or out-of-range
entry is refused in one line instead of leaving a default in force."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BOARDS = sorted((ROOT / "firmware" / "boards").glob("*/board.toml"))
GOOD = '[board]\nname = "x"\ncontrol = "timer"\n\n[pwm]\nperiod_counts = 8400\n'


def _gen(source, tmp_path):
    return subprocess.run(
        [sys.executable, ROOT / "scripts" / "gen_board.py", source, "--json", tmp_path / "b.json"],
        capture_output=True,
        text=True,
    )


@pytest.mark.parametrize("board", BOARDS, ids=[b.parent.name for b in BOARDS])
def test_every_shipped_board_generates(board, tmp_path):
    proc = _gen(board, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "b.json").read_text())["board"] == board.parent.name


@pytest.mark.parametrize(
    "old, new, cause",
    [
        ("period_counts", "period_count", "pwm.period_count: unknown key"),
        ("[pwm]", "[pwm]\nfrequency_hz = 1", "pwm.frequency_hz: unknown key"),
        ("[pwm]", "[timer]\nx = 1\n[pwm]", "timer: unknown table"),
        ('control = "timer"', 'control = "tick"', "board.control:"),
        ("period_counts = 8400", "period_counts = 0", "pwm.period_counts: an integer 1..2^20"),
        ("period_counts = 8400", "period_counts = 2097152", "pwm.period_counts: an integer"),
        ('name = "x"', 'name = "x y"', "board.name: an identifier"),
        ("[pwm]\nperiod_counts = 8400\n", "", "[pwm]: a table of period_counts"),
    ],
)
def test_a_bad_board_is_refused_in_one_line(tmp_path, old, new, cause):
    assert old in GOOD
    source = tmp_path / "board.toml"
    source.write_text(GOOD.replace(old, new))
    proc = _gen(source, tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"error: {source}: ") and cause in proc.stderr, proc.stderr
    assert not (tmp_path / "b.json").exists()
