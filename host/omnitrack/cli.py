"""The `omnitrack` command: dispatches to the subcommand modules in omnitrack.commands, and is
the one place where errors become an `error: ...` line and an exit status."""

import argparse
import os
import signal
import sys
import traceback

from omnitrack import __version__, builddir
from omnitrack.commands import campaign, can, gains, hil, log
from omnitrack.errors import DamagedLogError, InputError, OmnitrackError

# Exit statuses (`omnitrack log` adds 3 for a log read up to a cut).
EXIT_FAILED = 1  # a run, a check or a comparison that failed
EXIT_BAD_INPUT = 2  # bad input: nothing was done
EXIT_DAMAGED_LOG = 3  # a log damaged at a byte offset that the message names
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="omnitrack", description=__doc__)
    parser.add_argument("--version", action="version", version=f"omnitrack {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback on errors")
    parser.add_argument(
        "--build-dir",
        metavar="DIR",
        help=f"the build directory, with the plant, the firmware and the generated code "
        f"(default: ${builddir.ENV_VAR}, else {str(builddir.default()).replace('%', '%%')})",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)
    for module in (gains, hil, campaign, log, can):
        module.add_parser(subparsers)
    return parser


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def exit_status(exc: OmnitrackError) -> int:
    if isinstance(exc, DamagedLogError):
        return EXIT_DAMAGED_LOG
    return EXIT_BAD_INPUT if isinstance(exc, InputError) else EXIT_FAILED


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.build_dir:
        # through the environment, so that the processes of a run see the same directory
        os.environ[builddir.ENV_VAR] = os.path.abspath(args.build_dir)
    # SIGTERM unwinds like Ctrl-C, so that a run stops its processes and closes its files.
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        return args.func(args) or 0
    except OmnitrackError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        return exit_status(exc)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader went away (`omnitrack log info LOG | head`): end quietly, as a shell tool does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except OSError as exc:
        # a read-only or full file system, a folder in the way: the file and the cause, one line
        if args.debug:
            traceback.print_exc()
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
