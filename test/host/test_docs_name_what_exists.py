"""The documents name only what is there: every file a README or docs/*.md names in backticks is
in the checkout (a path from the checkout's root or from the document's folder; a bare name, a
file of that name anywhere in the checkout), or is one of the files that a run, a campaign, a
tuning or the build writes; every `make TARGET` they name is a target of the Makefile or mk/;
every mk/*.mk fragment is named in mk/README.md, and every module of the package and of
host/native in host/README.md: the lists cannot drift from the tree."""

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
}
# A header of the LCM library (its checks are what the shape check guards).
OUTSIDE = {"lcm_coretypes.h"}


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
    ]
    assert missing == [], f"{doc.relative_to(ROOT)} names what is not there: {missing}"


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
    assert named - targets == set(), f"{doc.relative_to(ROOT)}: no such target"


def test_every_make_fragment_is_named_in_the_folders_readme():
    readme = (ROOT / "mk" / "README.md").read_text()
    unnamed = [p.name for p in sorted((ROOT / "mk").glob("*.mk")) if f"`{p.name}`" not in readme]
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
