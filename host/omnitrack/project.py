"""Where the project's own files are: hil/plants.toml, the scenarios and campaigns, the robot
files they name. In a checkout they sit beside the package (host/omnitrack/../..); an installed
wheel carries a copy in omnitrack/_data (setup.py puts it there). Never the current directory,
so that every command runs from anywhere.

A relative path inside a scenario or campaign file is taken from the project's directory when
the file is one of the project's own (under root()): the shipped files name
`gains/paper_robot.toml` and `hil/scenarios/circle.toml` so. Any other file's relative paths
are taken from the current directory, as those on the command line are.
"""

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
PACKAGED = PACKAGE / "_data"


def installed() -> bool:
    """True for a wheel's install, which carries its data; False in a checkout."""
    return PACKAGED.is_dir()


def root() -> Path:
    """The directory holding hil/ and gains/."""
    return PACKAGED if installed() else PACKAGE.parent.parent


def checkout() -> Path | None:
    """The checkout the package runs from, with its Makefile; None for an installed wheel."""
    top = PACKAGE.parent.parent
    if installed() or not (top / "Makefile").is_file():
        return None
    return top


def path(*parts: str) -> Path:
    """A file of the project's own, e.g. path("hil", "plants.toml")."""
    return root().joinpath(*parts)


def named_in(name: str, file: Path) -> str:
    """The path `name` that the scenario or campaign `file` holds, as one to open from the
    current directory. Kept as written whenever that names the same file, so that the strings
    a run records (and a campaign's run names, which hash them) stay those of the file."""
    top = root()
    if Path(name).is_absolute() or not _inside(file, top) or _same_dir(top, Path.cwd()):
        return name
    return str(top / name)


def _inside(file: Path, top: Path) -> bool:
    return Path(file).resolve().is_relative_to(top.resolve())


def _same_dir(a: Path, b: Path) -> bool:
    try:
        return a.samefile(b)
    except OSError:
        return False
