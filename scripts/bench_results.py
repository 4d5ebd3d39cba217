"""Runs a benchmark's command and writes what it prints as a markdown results file, with the
command that produced it and the machine it ran on: build/results/NAME.md by default, or
docs/results/NAME.md to publish it (`make bench-NAME RESULTS=docs`).

Usage: bench_results.py --results build|docs --command "make bench-NAME ..." NAME -- COMMAND...

The output keeps the prose of docs/results/NAME.md, where there is one: only the block between
its two marks (BEGIN and END below) is replaced, so that publishing keeps the explanation above
it. The command's output goes to the terminal as it comes; the file is written (temp, then
rename) only when the command succeeds, and nothing is written when it fails."""

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN = "<!-- bench-results: begin"
END = "<!-- bench-results: end -->"
NAME = re.compile(r"^[a-z][a-z0-9-]*$")
DESTINATIONS = {"build": ROOT / "build" / "results", "docs": ROOT / "docs" / "results"}


class Refused(Exception):
    """Bad input: reported in one line, exit status 2."""


def machine() -> str:
    """One line: the CPUs this process may run on (as `nproc` counts them) and their model."""
    model = platform.machine() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Hardware", "cpu model") and value.strip():
                model = value.strip()
                break
    except OSError:
        pass
    return f"{len(os.sched_getaffinity(0))} CPUs (nproc), {model}"


def split_template(text: str, where: str) -> tuple[str, str]:
    """The prose before and after the generated block of a results file."""
    lines = text.splitlines(keepends=True)
    begins = [i for i, line in enumerate(lines) if line.startswith(BEGIN)]
    ends = [i for i, line in enumerate(lines) if line.strip() == END]
    if len(begins) != 1 or len(ends) != 1 or ends[0] < begins[0]:
        raise Refused(f"{where}: needs one '{BEGIN} ...' line and one '{END}' line after it")
    return "".join(lines[: begins[0]]), "".join(lines[ends[0] + 1 :])


def block(command: str, output: str) -> str:
    # Paths under the checkout are printed from its root, so the file does not name the machine's.
    output = output.replace(f"{ROOT}/", "").rstrip()
    fence = "```"
    while fence in output:
        fence += "`"
    return (
        f"{BEGIN}: written by `{command}`, edit the prose outside this block -->\n"
        f"Printed by `{command}` on {machine()}:\n\n"
        f"{fence}text\n{output}\n{fence}\n"
        f"{END}\n"
    )


def write(path: Path, text: str) -> None:
    tmp = tempfile.NamedTemporaryFile("w", dir=path.parent, prefix=f".{path.name}.", delete=False)
    try:
        with tmp:
            tmp.write(text)
        os.chmod(tmp.name, 0o666 & ~_umask())
        os.replace(tmp.name, path)
    except BaseException:
        Path(tmp.name).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def run(command: list[str]) -> tuple[int, str]:
    """Runs the command with its output shown as it comes, and returns its status and output."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    try:
        proc = subprocess.Popen(
            command, stdout=subprocess.PIPE, env=env, text=True, errors="replace"
        )
    except OSError as exc:
        raise Refused(f"{command[0]}: {exc.strerror}") from None
    printed = []
    try:
        for line in proc.stdout:
            sys.stdout.write(line)
            sys.stdout.flush()
            printed.append(line)
    except KeyboardInterrupt:
        proc.wait()
        return 130, ""
    return proc.wait(), "".join(printed)


def _refuse(message: str):
    raise Refused(message)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="bench_results.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--results", required=True, help="build (build/results/) or docs (docs/results/)"
    )
    parser.add_argument(
        "--command", required=True, help="the command a reader runs to measure it again"
    )
    parser.add_argument("name", help="the results file's name, NAME.md")
    parser.add_argument("run", nargs=argparse.REMAINDER, help="-- the benchmark's command")
    parser.error = lambda message: _refuse(message)
    args = parser.parse_args(argv)
    command = args.run[1:] if args.run[:1] == ["--"] else args.run
    if args.results not in DESTINATIONS:
        raise Refused(f"RESULTS={args.results}: must be build or docs")
    if not NAME.match(args.name):
        raise Refused(f"{args.name!r}: a results name is lower case letters, digits and '-'")
    if not command:
        raise Refused("no benchmark command after --")
    template = DESTINATIONS["docs"] / f"{args.name}.md"
    before, after = f"# {args.name}: `{args.command.strip()}`\n\n", ""
    if template.is_file():
        before, after = split_template(template.read_text(), str(template.relative_to(ROOT)))
    out = DESTINATIONS[args.results] / f"{args.name}.md"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise Refused(f"{out.parent}: {exc.strerror}") from None
    status, output = run(command)
    if status != 0:
        return status
    try:
        write(out, before + block(args.command.strip(), output) + after)
    except OSError as exc:
        raise Refused(f"{out}: {exc.strerror}") from None
    print(f"results: {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except Refused as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
