"""How the command draws the progress that bench runs report."""

import io

from omnitrack.commands.progress import ProgressDisplay
from omnitrack.hil.request import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_log_file_gets_a_line_per_tenth_of_each_run():
    out = io.StringIO()
    display = ProgressDisplay(stream=out)
    for step in range(0, 1001, 50):
        display.show(Progress("a", step, 1000))
        display.show(Progress("b", step // 2, 1000))
    display.finish()
    lines = out.getvalue().splitlines()
    assert [ln for ln in lines if ln.startswith("  a:")][-1] == "  a: step 1000/1000 (100 %)"
    assert len([ln for ln in lines if ln.startswith("  a:")]) == 11
    assert len([ln for ln in lines if ln.startswith("  b:")]) == 6


def test_a_terminal_gets_one_line_for_all_runs_and_a_newline_at_the_end():
    out = Terminal()
    display = ProgressDisplay(stream=out)
    display.show(Progress("a", 10, 100))
    display.show(Progress("b", 50, 100))
    assert out.getvalue().rsplit("\r", 1)[1].strip() == "a  10 % | b  50 %"
    display.finish()
    assert out.getvalue().endswith("\n") and "\n" not in out.getvalue()[:-1]


def test_quiet_draws_nothing():
    out = Terminal()
    display = ProgressDisplay(enabled=False, stream=out)
    display.show(Progress("a", 1, 2))
    display.finish()
    assert out.getvalue() == ""
