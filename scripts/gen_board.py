"""Generates a board's C configuration header and its JSON description from board.toml.

usage: gen_board.py BOARD.toml [--pwm-of OTHER.toml] --c OUT.h --json OUT.json
The header gives the firmware the board's constants; the JSON sits beside the firmware binary,
where the bench reads the PWM period that the plant must apply. With --pwm-of, the board takes
the PWM period of another board's description (a posix build that stands in for that board's
bridges, for comparing the two command for command). Outputs are written atomically.
"""

import argparse
import json
import os
import sys

from gen_ports import PortError, load_board
from genio import write_atomic


def load(path: str) -> dict:
    # the one check of a board.toml, the one the make fragment of the ports is written after
    board = load_board(path)
    return {"board": board["name"], "pwm_period_counts": board["pwm_period_counts"]}


def c_header(board: dict, source: str) -> str:
    return "\n".join(
        [
            f"/* ot_board_config.h: the constants of board '{board['board']}', generated from {source}.",
            " * Formats: PWM compare counts; do not edit. */",
            "#ifndef OT_BOARD_CONFIG_H",
            "#define OT_BOARD_CONFIG_H",
            "",
            f'#define OT_BOARD_NAME "{board["board"]}"',
            f"#define OT_BOARD_PWM_PERIOD {board['pwm_period_counts']}u   /* compare value at 100 % duty */",
            "/* What an executable says of its board, found in its file by the bench, which refuses a",
            " * run whose board.json says otherwise (host/omnitrack/hil/compiled.py). */",
            f'#define OT_BOARD_FACTS "omnitrack-board name={board["board"]} '
            f'pwm_period_counts={board["pwm_period_counts"]}"',
            "",
            "#endif /* OT_BOARD_CONFIG_H */",
            "",
        ]
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source")
    parser.add_argument("--pwm-of", dest="pwm_of")
    parser.add_argument("--c", dest="c_out")
    parser.add_argument("--json", dest="json_out")
    args = parser.parse_args(argv)
    try:
        board = load(args.source)
        if args.pwm_of:
            board["pwm_period_counts"] = load(args.pwm_of)["pwm_period_counts"]
    except PortError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.c_out:
        write_atomic(args.c_out, c_header(board, os.path.relpath(args.source)))
    if args.json_out:
        write_atomic(args.json_out, json.dumps(board, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
