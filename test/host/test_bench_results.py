"""scripts/bench_results.py, the results file of every `make bench-NAME`: it keeps a published
file's prose and replaces only its generated block, writes build/results/ or, with RESULTS=docs,
docs/results/, and writes nothing when the benchmark or its input is bad. Each case runs a copy of
the script in a checkout of its own (tmp_path), where the script finds its root; and every bench
target of mk/ runs through it, into a docs/results/ file whose marks it accepts."""

import importlib.util
import re
import shutil
import subprocess
import sys

import pytest

from host_support import ROOT

SCRIPT = ROOT / "scripts" / "bench_results.py"
PROSE = "# x\n\nWhat the figures mean.\n\n"
TAIL = "\nA note after the block.\n"


def _module():
    spec = importlib.util.spec_from_file_location("bench_results", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def checkout(tmp_path):
    (tmp_path / "scripts").mkdir()
    shutil.copy(SCRIPT, tmp_path / "scripts")
    (tmp_path / "docs" / "results").mkdir(parents=True)
    return tmp_path


def _published(
    checkout, block="<!-- bench-results: begin -->\nold figures\n<!-- bench-results: end -->\n"
):
    path = checkout / "docs" / "results" / "x.md"
    path.write_text(PROSE + block + TAIL)
    return path


def _run(checkout, results, *command, name="x"):
    argv = [
        sys.executable,
        str(checkout / "scripts" / "bench_results.py"),
        "--results",
        results,
        "--command",
        "make bench-x",
        name,
        "--",
        *command,
    ]
    return subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)


def _printing(text):
    return [sys.executable, "-c", f"print({text!r})"]


def test_publishing_replaces_the_block_and_keeps_the_prose(checkout):
    path = _published(checkout)
    out = _run(checkout, "docs", *_printing("whole step 3005"))
    assert out.returncode == 0, out.stderr
    assert "whole step 3005" in out.stdout  # shown as it runs, too
    text = path.read_text()
    assert text.startswith(PROSE) and text.endswith(TAIL)
    assert "old figures" not in text
    block = text[len(PROSE) : -len(TAIL)]
    assert "whole step 3005" in block and "`make bench-x`" in block and "(nproc)" in block
    assert (
        block.count("<!-- bench-results: begin") == 1
        and block.count("<!-- bench-results: end -->") == 1
    )


def test_the_build_copy_is_the_published_file_with_the_fresh_block(checkout):
    path = _published(checkout)
    assert _run(checkout, "build", *_printing("42")).returncode == 0
    built = (checkout / "build" / "results" / "x.md").read_text()
    assert "old figures" in path.read_text()  # the published file is left alone
    assert _run(checkout, "docs", *_printing("42")).returncode == 0
    assert built == path.read_text()


def test_a_second_publication_replaces_the_first(checkout):
    path = _published(checkout)
    assert _run(checkout, "docs", *_printing("first")).returncode == 0
    assert _run(checkout, "docs", *_printing("second")).returncode == 0
    text = path.read_text()
    assert "second" in text and "first" not in text
    assert text.startswith(PROSE) and text.endswith(TAIL)


def test_without_a_published_file_the_figures_stand_alone(checkout):
    out = _run(checkout, "build", *_printing("7 B"), name="fresh")
    assert out.returncode == 0, out.stderr
    text = (checkout / "build" / "results" / "fresh.md").read_text()
    assert "7 B" in text and text.startswith("# fresh")
    assert not (checkout / "docs" / "results" / "fresh.md").exists()


def test_paths_under_the_checkout_are_written_from_its_root(checkout):
    out = _run(checkout, "build", *_printing(f"log: {checkout}/build/bench-hil/run.lcmlog"))
    assert out.returncode == 0
    text = (checkout / "build" / "results" / "x.md").read_text()
    assert "log: build/bench-hil/run.lcmlog" in text and str(checkout) not in text


def test_output_with_a_fence_stays_inside_the_block(checkout):
    path = _published(checkout)
    assert _run(checkout, "docs", *_printing("```\nnot the end")).returncode == 0
    fences = re.findall(r"^(`{3,})", path.read_text(), flags=re.M)
    assert fences[0] == fences[-1] and len(fences[0]) > 3


def test_a_failing_benchmark_writes_nothing(checkout):
    path = _published(checkout)
    before = path.read_text()
    out = _run(checkout, "docs", sys.executable, "-c", "print('half'); raise SystemExit(5)")
    assert out.returncode == 5
    assert path.read_text() == before
    assert not (checkout / "build").exists() or not list((checkout / "build").rglob("*.md"))
    assert [p.name for p in path.parent.iterdir()] == ["x.md"]  # no temp file left


@pytest.mark.parametrize(
    "text",
    [
        "no marks at all\n",
        "<!-- bench-results: begin -->\nnever ended\n",
        "<!-- bench-results: end -->\n<!-- bench-results: begin -->\n",
        "<!-- bench-results: begin -->\n<!-- bench-results: end -->\n" * 2,
    ],
    ids=["no-marks", "no-end", "end-first", "two-blocks"],
)
def test_a_published_file_without_one_block_is_refused_before_the_benchmark_runs(checkout, text):
    path = checkout / "docs" / "results" / "x.md"
    path.write_text(text)
    ran = checkout / "ran"
    out = _run(checkout, "build", sys.executable, "-c", f"open({str(ran)!r}, 'w')")
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and out.stderr.startswith("error: docs/results/x.md:")
    assert not ran.exists() and path.read_text() == text
    assert not (checkout / "build" / "results" / "x.md").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["--results", "elsewhere", "--command", "c", "x", "--", "true"],
        ["--results", "docs", "--command", "c", "../x", "--", "true"],
        ["--results", "docs", "--command", "c", "x", "--"],
        ["--results", "docs", "--command", "c", "x", "--", "/no/such/benchmark"],
        ["--results", "docs", "x", "--", "true"],
        [],
    ],
    ids=["results", "name", "no-command", "missing-command", "no-command-line", "nothing"],
)
def test_bad_input_is_one_line_and_status_2(checkout, argv):
    out = subprocess.run(
        [sys.executable, str(checkout / "scripts" / "bench_results.py"), *argv],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and out.stderr.startswith("error: ")
    assert "Traceback" not in out.stderr
    assert list((checkout / "docs" / "results").iterdir()) == []


def _bench_recipes() -> dict:
    """Each bench target of mk/ and its recipe's lines."""
    recipes, current = {}, None
    for fragment in sorted((ROOT / "mk").glob("*.mk")):
        for line in fragment.read_text().splitlines():
            rule = re.match(r"^(bench-[\w-]+)\s*:(?!=)", line)
            if rule:
                current = recipes.setdefault(rule.group(1), [])
            elif current is not None and line.startswith("\t"):
                current.append(line)
            elif not line.startswith("\t"):
                current = None
    return recipes


def test_every_bench_target_writes_a_results_file_that_docs_results_can_take():
    recipes = _bench_recipes()
    writing = {t for t, lines in recipes.items() if any("$(BENCH_RESULTS)" in ln for ln in lines)}
    # A helper target is run by one that writes (bench-firmware runs bench-firmware-figures).
    helpers = {t for t in recipes if any(t in ln for w in writing for ln in recipes[w])}
    assert writing and set(recipes) == writing | helpers
    module = _module()
    for target in sorted(writing):
        path = ROOT / "docs" / "results" / f"{target.removeprefix('bench-')}.md"
        assert path.is_file(), f"{target} has no {path.relative_to(ROOT)}"
        module.split_template(path.read_text(), str(path))  # one block, or it refuses
