"""The `omnitrack` command: dispatches to the subcommand modules in omnitrack.commands."""

import argparse
import os
import sys
import traceback

from omnitrack import __version__
from omnitrack.errors import UserError


def _subcommand_modules():
    from omnitrack.commands import gains

    modules = [gains]
    for name in ("hil", "log"):
        try:
            modules.append(__import__(f"omnitrack.commands.{name}", fromlist=["add_parser"]))
        except ModuleNotFoundError as exc:
            if exc.name != f"omnitrack.commands.{name}":
                raise
    return modules


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="omnitrack", description=__doc__)
    parser.add_argument("--version", action="version", version=f"omnitrack {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback on errors")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for module in _subcommand_modules():
        module.add_parser(subparsers)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args) or 0
    except UserError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        return exc.status
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`omnitrack log info LOG | head`): end quietly, as a shell tool does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
