"""The documents name only what is there: every file a README or docs/*.md names in backticks is
in the checkout (a path from the checkout's root or from the document's folder; a bare name, a
file of that name anywhere in the checkout), or is one of the files that a run, a campaign, a
tuning or the build writes; every `make TARGET` they name is a target of the Makefile or mk/;
a name with an upper-case placeholder (`docs/results/NAME.md`, `make bench-NAME`) must match at
least one; every mk/*.mk fragment is named in mk/README.md, every results file in
docs/results/README.md, and every module of the package and of host/native in host/README.md:
the lists cannot drift from the tree."""

import re
import subprocess

import pytest

from host_support import ROOT

DOCS = [
    ROOT / "README.md",
    *sorted(ROOT.glob("*/README.md")),
    *sorted((ROOT / "docs").rglob("*.md")),
]
FILE = re.compile(
    r"^[\w.\-/]+\.(py|md|toml|c|h|cpp|hpp|mk|lcm|dbc|ld|sh|yml|yaml|json|csv|ini|cfg)$"
)
# What a run, a campaign, `gains tune` or the build writes, which the documents describe by name.
WRITTEN = {
    "metrics.json",
    "timing.json",
    "summary.json",
    "record.json",
    "outcome.json",
    "pareto.csv",
    "chosen.toml",
    "chosen_gains.h",
    "provenance.json",
    "run.can.dbc",
    "board.json",
    "size.json",
    "ot_lcm_check.h",
    "ot_board_config.h",
    "omnitrack_sensors_t.h",
    "plan.json",
    "identified.toml",
    "identified.json",
}
# A header of the LCM library (its checks are what the shape check guards).
OUTSIDE = {"lcm_coretypes.h"}
# The part a reader fills in, NAME in `docs/results/NAME.md` or `make bench-NAME`: one word, so
# that a file in capitals that is not there (`TODO.md`) is still reported.
PLACEHOLDER = re.compile(r"(NAME)")


def _pattern(name: str):
    """The names `name` stands for, if it has a placeholder; else None."""
    parts = PLACEHOLDER.split(name)
    if len(parts) == 1:
        return None
    return re.compile("".join("[\\w.-]+" if i % 2 else re.escape(p) for i, p in enumerate(parts)))


def _checked_in() -> set:
    out = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    return set(out.split())


def _named_files(doc):
    for match in re.finditer(r"`([^`\s]+)`", doc.read_text()):
        name = match.group(1).rstrip(".,:;)")
        placeholder = name.split("/", 1)[0].isupper()  # DIR/summary.json: a folder the user names
        if FILE.match(name) and not name.startswith(("build/", "/")) and not placeholder:
            yield name


def _there(name: str, doc, files: set) -> bool:
    """Whether the checkout holds `name`: a file or folder from its root or the document's
    folder, or (a table of a folder's parts) a file under the document's folder ending so."""
    here = str(doc.parent.relative_to(ROOT))
    here = "" if here == "." else f"{here}/"
    for path in (name, f"{here}{name}"):
        if path in files or any(f.startswith(f"{path.rstrip('/')}/") for f in files):
            return True
    return any(f.startswith(here) and f.endswith(f"/{name}") for f in files)


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: str(d.relative_to(ROOT)))
def test_every_file_a_document_names_is_there(doc):
    files = _checked_in()
    names = {f.rsplit("/", 1)[-1] for f in files} | WRITTEN | OUTSIDE
    missing = [
        name
        for name in _named_files(doc)
        if not (_there(name, doc, files) if "/" in name else name in names)
        and not _stands_for_some(name, doc, files | names)
    ]
    assert missing == [], f"{doc.relative_to(ROOT)} names what is not there: {missing}"


def _stands_for_some(name: str, doc, candidates: set) -> bool:
    pattern = _pattern(name)
    here = str(doc.parent.relative_to(ROOT))
    return pattern is not None and any(
        pattern.fullmatch(f) or pattern.fullmatch(f"{here}/{f}") for f in candidates
    )


def _targets() -> set:
    targets = set()
    for fragment in [ROOT / "Makefile", *sorted((ROOT / "mk").glob("*.mk"))]:
        for line in fragment.read_text().splitlines():
            rule = re.match(r"^([\w.-]+(?:\s+[\w.-]+)*)\s*:(?!=)", line)
            if rule:
                targets.update(rule.group(1).split())
    return targets


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: str(d.relative_to(ROOT)))
def test_every_make_target_a_document_names_is_a_target(doc):
    targets = _targets()
    named = set(re.findall(r"`make ([a-z][\w-]*)", doc.read_text()))
    unknown = {
        name
        for name in named - targets
        if not (_pattern(name) and any(_pattern(name).fullmatch(t) for t in targets))
    }
    assert unknown == set(), f"{doc.relative_to(ROOT)}: no such target"


def test_a_placeholder_stands_only_for_what_is_there():
    targets = _targets()
    assert any(_pattern("bench-NAME").fullmatch(t) for t in targets)
    assert not any(_pattern("no-such-NAME").fullmatch(t) for t in targets)
    files = _checked_in()
    assert _stands_for_some("docs/results/NAME.md", ROOT / "README.md", files)
    assert not _stands_for_some("docs/nowhere/NAME.md", ROOT / "README.md", files)


def test_every_make_fragment_is_named_in_the_folders_readme():
    readme = (ROOT / "mk" / "README.md").read_text()
    unnamed = [p.name for p in sorted((ROOT / "mk").glob("*.mk")) if f"`{p.name}`" not in readme]
    assert unnamed == []


def test_every_results_file_is_named_in_the_results_index():
    index = (ROOT / "docs" / "results" / "README.md").read_text()
    results = sorted((ROOT / "docs" / "results").glob("*.md"))
    assert results, "docs/results/ holds no results"
    unnamed = [p.name for p in results if p.name != "README.md" and f"`{p.name}`" not in index]
    assert unnamed == []


def test_the_check_sees_a_file_that_is_not_there(tmp_path):
    doc = tmp_path / "x.md"
    doc.write_text("see `host/omnitrack/no_such_module.py` and `nowhere.toml`\n")
    assert list(_named_files(doc)) == ["host/omnitrack/no_such_module.py", "nowhere.toml"]
    files = _checked_in()
    assert "host/omnitrack/no_such_module.py" not in files
    assert "nowhere.toml" not in {f.rsplit("/", 1)[-1] for f in files}


def _quoted(text: str) -> set:
    return {f"`{q}`" for q in re.findall(r"`([^`]+)`", text)}


def test_every_module_of_the_package_is_named_in_host_readme():
    readme = (ROOT / "host" / "README.md").read_text()
    package = ROOT / "host" / "omnitrack"
    modules = [p for p in package.rglob("*.py") if p.name != "__init__.py"]
    modules += sorted((ROOT / "host" / "native").glob("*.c"))
    unnamed = [
        str(p.relative_to(ROOT))
        for p in sorted(modules)
        if not {f"`{p.name}`", f"`{p.stem}`", f"`{p.relative_to(ROOT)}`"} & _quoted(readme)
    ]
    assert unnamed == []


def test_the_top_level_readme_stays_a_ten_minute_read():
    # Results and long explanations live in docs/ and docs/results/, which it links.
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 250
    assert "`docs/results/README.md`" in "\n".join(lines)
