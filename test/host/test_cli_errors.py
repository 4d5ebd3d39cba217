"""The error boundary of the `omnitrack` command (host/omnitrack/cli.py): each exception is one
line and an exit status, a traceback only with --debug, before or after the subcommand."""

import threading
import warnings

import pytest

from omnitrack import cli
from omnitrack.commands import can, gains
from omnitrack.errors import DamagedLogError, InputError, RunError

HINT = " (run again with --debug for the traceback)"


def _raising(exc):
    def run(args):
        raise exc

    return run


def _main(capsys, argv):
    status = cli.main(argv)
    out = capsys.readouterr()
    return status, out.err


@pytest.mark.parametrize(
    "exc, status, line",
    [
        (InputError("robot.toml: robot.mass_kg: must be > 0"), 2, "robot.toml: robot.mass_kg"),
        (DamagedLogError("run.lcmlog: no complete event at byte 0"), 3, "run.lcmlog: no complete"),
        (RunError("the firmware died"), 1, "the firmware died"),
        (KeyError("bound_ms"), 1, "internal error: KeyError: 'bound_ms'" + HINT),
        (MemoryError(), 1, "internal error: MemoryError" + HINT),
        (RecursionError("maximum recursion depth exceeded"), 1, "internal error: RecursionError"),
        (IsADirectoryError(21, "Is a directory", "out.h"), 2, "out.h: Is a directory"),
        (InputError("first\nsecond\n"), 2, "first; second"),
    ],
)
def test_an_exception_is_one_line_and_a_status(monkeypatch, capsys, exc, status, line):
    monkeypatch.setattr(gains, "run_build", _raising(exc))
    got, err = _main(capsys, ["gains", "build", "r.toml", "-o", "h.h"])
    assert got == status
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {line}"), err
    assert "Traceback" not in err


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_the_traceback_before_or_after_the_subcommand(monkeypatch, capsys, where):
    monkeypatch.setattr(gains, "run_build", _raising(KeyError("bound_ms")))
    words = ["gains", "build", "r.toml", "-o", "h.h"]
    argv = ["--debug", *words] if where == "before" else [*words, "--debug"]
    status, err = _main(capsys, argv)
    assert status == 1
    assert "Traceback" in err and "KeyError: 'bound_ms'" in err
    assert err.splitlines()[-1] == "error: internal error: KeyError: 'bound_ms'"


def test_a_refused_command_line_is_one_line(capsys):
    status, err = _main(capsys, ["can", "busload", "--loop-hz", "nan"])
    assert status == 2
    assert err.splitlines() == [
        "error: omnitrack can busload: argument --loop-hz: must be from 1 to 10000 Hz (a "
        "control period of 100 us to 1 s, the firmware's range), got 'nan' "
        "(see omnitrack can busload --help)"
    ]
    status, err = _main(capsys, ["hil"])
    assert status == 2 and len(err.splitlines()) == 1 and "required" in err


def test_an_error_in_a_type_function_is_caught_too(monkeypatch, capsys):
    # argparse turns only ValueError, TypeError and ArgumentTypeError into its own message
    monkeypatch.setattr(can, "_loop_hz", _raising(RecursionError("deep")))
    status, err = _main(capsys, ["can", "busload", "--loop-hz", "5"])
    assert (status, err) == (1, "error: internal error: RecursionError: deep" + HINT + "\n")
    status, err = _main(capsys, ["can", "busload", "--loop-hz", "5", "--debug"])
    assert status == 1 and "Traceback" in err


def test_warnings_and_thread_errors_are_one_line_each(monkeypatch, capsys):
    def run(args):
        warnings.warn("overflow encountered\nin multiply", RuntimeWarning, stacklevel=1)
        t = threading.Thread(target=_raising(ValueError("lost")), args=(None,), name="reader")
        t.start()
        t.join()
        return 0

    monkeypatch.setattr(gains, "run_build", run)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        status, err = _main(capsys, ["gains", "build", "r.toml", "-o", "h.h"])
    assert status == 0
    assert err.splitlines() == [
        "warning: RuntimeWarning: overflow encountered; in multiply",
        "warning: internal error in thread reader: ValueError: lost" + HINT,
    ]


def test_help_and_version_still_exit_0(capsys):
    for argv in (["--help"], ["--version"], ["hil", "run", "--help"]):
        with pytest.raises(SystemExit) as stop:
            cli.main(argv)
        assert stop.value.code == 0
    assert "--debug" in capsys.readouterr().out
