"""The layers of the Python package: every import goes to the same layer or a lower one, and no
two modules import each other, directly or round a loop. Imports inside functions count."""

import ast
import re

import pytest

from host_support import ROOT

PACKAGE = ROOT / "host" / "omnitrack"

# Lowest first. A module belongs to the layer of the longest prefix that names it.
LAYERS = [
    (
        "foundation",
        [
            "omnitrack",
            "omnitrack.errors",
            "omnitrack.project",
            "omnitrack.builddir",
            "omnitrack.atomic_files",
            "omnitrack.tomlfile",
            "omnitrack.input_files",
        ],
    ),
    ("design", ["omnitrack.design"]),
    ("messages", ["omnitrack.messages"]),
    ("logs and metrics", ["omnitrack.logs"]),
    ("bench", ["omnitrack.hil"]),
    ("campaign", ["omnitrack.campaign"]),
    ("planning", ["omnitrack.planning"]),
    ("commands", ["omnitrack.commands"]),
    ("cli", ["omnitrack.cli", "omnitrack.__main__"]),
]


def module_names(root=PACKAGE):
    """{dotted module name: file} of the package under `root`."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def imports_of(name, path, modules):
    """The package's modules that module `name` imports, with the packages they sit in."""
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            # `from a import b` imports the module a.b if there is one, else a name of a
            targets = [
                f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names
            ]
        else:
            continue
        for target in targets:
            while target and target not in modules:
                target = target.rpartition(".")[0]  # a name inside a module: the module
            found.update(_with_packages(target))
    # importing a.b.c runs the packages a and a.b first, for the importer as for what it imports
    found.update(_with_packages(name))
    found.discard(name)
    found.discard("")
    return found


def _with_packages(name):
    parts = name.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts) + 1)}


def import_graph(root=PACKAGE):
    modules = module_names(root)
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def layer_of(name, layers=LAYERS):
    best = None
    for index, (_, prefixes) in enumerate(layers):
        for prefix in prefixes:
            if name == prefix or name.startswith(prefix + "."):
                if best is None or len(prefix) > best[1]:
                    best = (index, len(prefix))
    return None if best is None else best[0]


def upward_imports(graph, layers=LAYERS):
    bad = []
    for name, targets in graph.items():
        for target in targets:
            if layer_of(target, layers) > layer_of(name, layers):
                bad.append(
                    f"{name} ({layers[layer_of(name, layers)][0]}) imports {target} "
                    f"({layers[layer_of(target, layers)][0]})"
                )
    return sorted(bad)


def cycles(graph):
    """The strongly connected components with more than one module (Tarjan), as sorted lists."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


@pytest.fixture(scope="module")
def graph():
    return import_graph()


def test_every_module_has_a_layer(graph):
    assert [m for m in graph if layer_of(m) is None] == []
    assert len(graph) > 30, "the walk found too few modules to mean anything"


def test_no_import_goes_up_a_layer(graph):
    assert upward_imports(graph) == []


def test_no_import_cycle(graph):
    assert cycles(graph) == []


def test_the_design_layer_needs_no_build(graph):
    """Gains are designed without the build: nothing under design loads generated code."""
    for name, targets in graph.items():
        if layer_of(name) <= 1:
            assert not {t for t in targets if layer_of(t) > 1}, name


def test_one_module_names_the_checkout_by_its_depth():
    """The checkout is found in one place, omnitrack/project.py, from the package's location;
    binaries through the build directory setting, not the depth of another source file."""
    depth = re.compile(r"\.parents\[|\.parent\.parent")
    found = [
        p.relative_to(PACKAGE).as_posix()
        for p in PACKAGE.rglob("*.py")
        if depth.search(p.read_text())
    ]
    assert found == ["project.py"]


def test_no_two_modules_share_a_name():
    """A module's name says what it holds, once. The subcommand modules share theirs with what
    they drive (commands/gains.py runs design/gains.py)."""
    names = {}
    for name in module_names():
        if not name.startswith("omnitrack.commands."):
            names.setdefault(name.rpartition(".")[2], []).append(name)
    repeated = {k: v for k, v in names.items() if len(v) > 1}
    assert repeated == {}


def _package(tmp_path, files):
    root = tmp_path / "omnitrack"
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def test_the_checks_catch_an_upward_import_and_a_cycle(tmp_path):
    # The checks above must be able to fail: a design module importing the bench, and two
    # log modules importing each other inside functions.
    root = _package(
        tmp_path,
        {
            "__init__.py": "",
            "design/__init__.py": "",
            "design/robot.py": "from omnitrack.hil import bench\n",
            "logs/__init__.py": "",
            "logs/a.py": "def f():\n    from omnitrack.logs import b\n",
            "logs/b.py": "def g():\n    from . import a\n",
            "hil/__init__.py": "",
            "hil/bench.py": "import omnitrack.logs.a\n",
        },
    )
    g = import_graph(root)
    assert g["omnitrack.logs.a"] >= {"omnitrack.logs.b", "omnitrack.logs", "omnitrack"}
    assert upward_imports(g) == [
        "omnitrack.design.robot (design) imports omnitrack.hil (bench)",
        "omnitrack.design.robot (design) imports omnitrack.hil.bench (bench)",
    ]
    assert cycles(g) == [["omnitrack.logs.a", "omnitrack.logs.b"]]


def _private_imports(root=PACKAGE):
    """(importer, module, name) of each `_name` that a commands module imports from another."""
    commands = root / "commands"
    found = []
    for path in sorted(commands.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                "omnitrack.commands"
            ):
                found += [(path.stem, node.module, a.name) for a in node.names if a.name[0] == "_"]
            elif isinstance(node, ast.Attribute) and node.attr.startswith("_"):
                value = node.value
                if isinstance(value, ast.Name) and (commands / f"{value.id}.py").is_file():
                    if value.id != path.stem:
                        found.append((path.stem, f"omnitrack.commands.{value.id}", node.attr))
    return found


def test_no_command_module_uses_another_s_private_helper():
    """What two subcommand groups share sits in a module of its own (options.py, summary.py,
    progress.py), under a public name: a private helper is its module's alone."""
    assert _private_imports() == []


def test_the_check_sees_a_private_helper_taken_from_another_command(tmp_path):
    root = _package(
        tmp_path,
        {
            "commands/__init__.py": "",
            "commands/log.py": "def _metrics():\n    pass\n",
            "commands/hil.py": "from omnitrack.commands.log import _metrics\n",
            "commands/can.py": "from omnitrack.commands import log\nlog._metrics()\n",
        },
    )
    assert sorted(_private_imports(root)) == [
        ("can", "omnitrack.commands.log", "_metrics"),
        ("hil", "omnitrack.commands.log", "_metrics"),
    ]
