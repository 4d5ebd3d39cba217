"""The `omnitrack` command: dispatches to the subcommand modules in omnitrack.commands, and is
the one place where an error becomes one `error: ...` line and an exit status: 2 for bad input
(a refused command line included), 3 for a damaged log, 1 for a failed run or check and for an
internal error, whose traceback --debug shows."""

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
import traceback
import warnings

from omnitrack import __version__, builddir
from omnitrack.errors import DamagedLogError, InputError, OmnitrackError

# Exit statuses (`omnitrack log` also returns 3 itself, for a log read up to a cut).
EXIT_FAILED = 1  # a run, a check or a comparison that failed; an internal error
EXIT_BAD_INPUT = 2  # bad input: nothing was done
EXIT_DAMAGED_LOG = 3  # a log damaged at a byte offset that the message names
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141

DEBUG = "--debug"
DEBUG_HELP = "show the traceback on errors (before or after the subcommand)"
# An error line stays readable even when its message quotes a hostile input.
MAX_LINE = 2000


class UsageError(InputError):
    """A command line that argparse refuses."""


class _Parser(argparse.ArgumentParser):
    """The parser of the command and, as argparse makes subparsers of their parent's class, of
    every subcommand: a refused command line raises UsageError (one line, not the usage text),
    and --debug is taken at every level."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # SUPPRESS: a subcommand without --debug leaves the top level's value alone
        self.add_argument(DEBUG, action="store_true", default=argparse.SUPPRESS, help=DEBUG_HELP)

    def error(self, message):
        raise UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


COMMANDS = (
    "gains",
    "hil",
    "path",
    "identify",
    "campaign",
    "log",
    "can",
)  # the modules of omnitrack.commands


def _named_command(argv) -> str | None:
    """The command the command line names (its first word that is one), or None."""
    words = [str(w) for w in (sys.argv[1:] if argv is None else argv)]
    return next((w for w in words if w in COMMANDS), None)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or, given `only`, of that command alone: a command starts
    without importing the others (a campaign's modules take a fifth of a second)."""
    parser = _Parser(prog="omnitrack", description=__doc__)
    parser.set_defaults(debug=False)
    parser.add_argument("--version", action="version", version=f"omnitrack {__version__}")
    parser.add_argument(
        "--build-dir",
        metavar="DIR",
        help=f"the build directory, with the plant, the firmware and the generated code "
        f"(default: ${builddir.ENV_VAR}, else {str(builddir.default()).replace('%', '%%')})",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        if only is None or name == only:
            # imported here, so that a failure to import one is reported as an error line too
            importlib.import_module(f"omnitrack.commands.{name}").add_parser(subparsers)
    return parser


def parse(argv=None) -> argparse.Namespace:
    """The parsed command line, by the parser of the command it names; a line that parser
    refuses is parsed again by the whole one (a command's name may be an option's value)."""
    only = _named_command(argv)
    if only is not None:
        try:
            return build_parser(only).parse_args(argv)
        except UsageError:
            pass
    return build_parser().parse_args(argv)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def exit_status(exc: OmnitrackError) -> int:
    if isinstance(exc, DamagedLogError):
        return EXIT_DAMAGED_LOG
    return EXIT_BAD_INPUT if isinstance(exc, InputError) else EXIT_FAILED


def _debug_requested(argv) -> bool:
    """Whether --debug is on the command line, known before argparse runs, for an error raised
    while it parses (a type function's)."""
    words = [str(w) for w in (sys.argv[1:] if argv is None else argv)]
    if "--" in words:
        words = words[: words.index("--")]
    return DEBUG in words


def _one_line(text: str) -> str:
    line = "; ".join(part.strip() for part in text.splitlines() if part.strip())
    return line if len(line) <= MAX_LINE else line[: MAX_LINE - 4] + " ..."


def _describe(exc: BaseException | None) -> str:
    if exc is None:
        return "an exception with no value"
    try:
        text = str(exc)
    except Exception:  # a message that cannot be made is no reason to lose the error's type
        text = ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _internal(exc: BaseException | None, debug: bool, where: str = "") -> str:
    hint = "" if debug else " (run again with --debug for the traceback)"
    return _one_line(f"internal error{where}: {_describe(exc)}") + hint


@contextlib.contextmanager
def _one_line_reports(debug: bool):
    """Python's own reports on stderr, one line each while a command runs: a warning, and an
    exception that ends a thread or is raised where none can catch it (a __del__)."""
    if debug:
        yield
        return
    saved = warnings.showwarning, threading.excepthook, sys.unraisablehook

    def warning(message, category, filename, lineno, file=None, line=None):
        print(f"warning: {category.__name__}: {_one_line(str(message))}", file=sys.stderr)

    def thread_error(a):
        if a.exc_type is not SystemExit:
            name = f" in thread {a.thread.name}" if a.thread is not None else ""
            print(f"warning: {_internal(a.exc_value, debug, name)}", file=sys.stderr)

    def unraisable(u):
        print(f"warning: {_internal(u.exc_value, debug, ' (ignored)')}", file=sys.stderr)

    warnings.showwarning = warning
    threading.excepthook = thread_error
    sys.unraisablehook = unraisable
    try:
        yield
    finally:
        warnings.showwarning, threading.excepthook, sys.unraisablehook = saved


def _report(exc: BaseException, debug: bool) -> int:
    """The error line and exit status of an exception that ended the command."""
    if isinstance(exc, KeyboardInterrupt):
        print("error: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    if isinstance(exc, BrokenPipeError):
        # the reader went away (`omnitrack log info LOG | head`): end quietly, as a shell tool does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    if debug:
        traceback.print_exception(exc)
    if isinstance(exc, OmnitrackError):
        line, status = _one_line(str(exc)), exit_status(exc)
    elif isinstance(exc, OSError):
        # a read-only or full file system, a folder in the way: the file and the cause, one line
        where = f"{exc.filename}: " if exc.filename else ""
        line, status = _one_line(f"{where}{exc.strerror or _describe(exc)}"), EXIT_BAD_INPUT
    else:
        line, status = _internal(exc, debug), EXIT_FAILED
    print(f"error: {line}", file=sys.stderr)
    return status


def main(argv=None) -> int:
    debug = _debug_requested(argv)
    with _one_line_reports(debug):
        try:
            args = parse(argv)
            debug = args.debug
            if args.build_dir:
                # through the environment, so that the processes of a run see the same directory
                os.environ[builddir.ENV_VAR] = os.path.abspath(args.build_dir)
            # SIGTERM unwinds like Ctrl-C, so that a run stops its processes and closes its files
            signal.signal(signal.SIGTERM, _interrupt)
            return args.func(args) or 0
        except SystemExit:
            raise  # --help and --version
        except (Exception, KeyboardInterrupt) as exc:
            return _report(exc, debug)


if __name__ == "__main__":
    sys.exit(main())
