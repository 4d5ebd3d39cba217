"""Generates the make fragment of the firmware's ports from their folders' declarations.

usage: gen_ports.py FIRMWARE_DIR --mk OUT.mk [--json OUT.json]
Reads FIRMWARE_DIR/boards/<board>/board.toml and FIRMWARE_DIR/links/<link>/link.toml (the keys
are in firmware/README.md, "Ports") and writes, for every image a board declares (each link it
supports, each of its variants), the variables that mk/firmware.mk's one image template reads:
FW_PORTS, and per image folder FW_PORT_<what>_<folder>. The JSON is the same facts for the
bench (the image QEMU boots, a board's budgets). A bad declaration is refused in one line
(exit 2) and nothing is written; outputs are written atomically.
"""

import argparse
import json
import re
import sys
import tomllib
from pathlib import Path

from genio import write_atomic

TOOLCHAINS = ("host", "arm")
CONTROLS = ("lock-step", "timer")
# The build's parts a link may need; mk/firmware.mk says what each brings on each toolchain.
NEEDS = ("can-codec", "lcm-types")
EXECUTABLE = {"host": "omnitrack-fw", "arm": "omnitrack-fw.elf"}

BOARD_KEYS = {
    "board": {
        "name",
        "control",
        "toolchain",
        "sources",
        "include",
        "links",
        "variant",
        "cpu",
        "cflags",
        "ldflags",
        "ldlibs",
        "linker_script",
        "linker_includes",
    },
    "pwm": {"period_counts"},
    "variant": None,  # a table of variants, each VARIANT_KEYS
    "size": {"script", "flash", "ram", "stack"},
    "qemu": {"machine", "variant"},
    "flash": {"address", "openocd_target", "dfu_device"},
}
REQUIRED_BOARD = ("board", "pwm")
VARIANT_KEYS = {"sources", "pwm_of", "links"}
LINK_KEYS = {"link": {"name", "main", "sources", "include", "needs"}, "uses": None}

# A name is a make word and a folder name; a flag a make word the shell takes as it is.
NAME = re.compile(r"[a-z][a-z0-9]*(-[a-z0-9]+)*")
FLAG = re.compile(r"-[A-Za-z0-9_=,.+/:-]+")
PATH = re.compile(r"[A-Za-z0-9_.+-]+(/[A-Za-z0-9_.+-]+)*")


class PortError(Exception):
    pass


def read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise PortError(f"{path}: {exc}") from None


def _tables(path: Path, doc: dict, spec: dict, required) -> None:
    # a misspelt key would otherwise leave its default in force without a word
    for table in required:
        if not isinstance(doc.get(table), dict):
            keys = ", ".join(sorted(spec[table]))
            raise PortError(f"{path}: [{table}]: a table of {keys}")
    unknown = sorted(set(doc) - set(spec))
    if unknown:
        raise PortError(f"{path}: {unknown[0]}: unknown table")
    for table, keys in spec.items():
        if table not in doc:
            continue
        if not isinstance(doc[table], dict):
            raise PortError(f"{path}: {table}: a table")
        if keys is not None:
            bad = sorted(set(doc[table]) - keys)
            if bad:
                raise PortError(f"{path}: {table}.{bad[0]}: unknown key")


def _strings(path: Path, where: str, value, pattern: re.Pattern, what: str) -> list:
    if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
        raise PortError(f"{path}: {where}: a list of strings")
    for v in value:
        if not pattern.fullmatch(v) or (pattern is PATH and ".." in v.split("/")):
            raise PortError(f"{path}: {where}: {v!r} is not {what}")
    return list(value)


def _files(path: Path, where: str, value, folder: Path, suffix: str = "") -> list:
    names = _strings(path, where, value, PATH, "a path inside the folder")
    for name in names:
        if not (folder / name).is_file() or not name.endswith(suffix):
            kind = f"a {suffix} file" if suffix else "a file"
            raise PortError(f"{path}: {where}: {name!r} is not {kind} of {folder}")
    if len(set(names)) != len(names):
        raise PortError(f"{path}: {where}: a file named twice")
    return names


def _integer(path: Path, where: str, value, low: int, high: int, shown: str = "") -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and low <= value <= high):
        raise PortError(f"{path}: {where}: an integer {low}..{shown or high}")
    return value


def _name(path: Path, where: str, value) -> str:
    if not (isinstance(value, str) and NAME.fullmatch(value)):
        raise PortError(f"{path}: {where}: a name of lower-case letters, digits and '-'")
    return value


def load_board(path) -> dict:
    """board.toml, checked: its keys, their types and ranges, and the files it names in its
    folder. What it says of other boards and links is checked by load_tree."""
    path = Path(path)
    folder = path.parent
    doc = read_toml(path)
    _tables(path, doc, BOARD_KEYS, REQUIRED_BOARD)
    b = doc["board"]
    name = b.get("name")
    # a C string, a make word and a folder's name
    if not (isinstance(name, str) and name.isidentifier() and name.isascii()):
        raise PortError(f"{path}: board.name: an identifier")
    control = b.get("control")
    if control not in CONTROLS:
        raise PortError(f'{path}: board.control: "lock-step" or "timer", got {control!r}')
    toolchain = b.get("toolchain", "host")
    if toolchain not in TOOLCHAINS:
        raise PortError(f'{path}: board.toolchain: "host" or "arm", got {toolchain!r}')
    period = _integer(
        path, "pwm.period_counts", doc["pwm"].get("period_counts"), 1, 1 << 20, "2^20"
    )
    board = {
        "name": name,
        "control": control,
        "toolchain": toolchain,
        "folder": folder,
        "toml": path,
        "pwm_period_counts": period,
        "sources": _files(path, "board.sources", b.get("sources", []), folder, ".c"),
        "include": _strings(path, "board.include", b.get("include", ["."]), PATH, "a folder"),
        "links": _strings(path, "board.links", b.get("links", []), NAME, "a link's name"),
    }
    for key in ("cpu", "cflags", "ldflags", "ldlibs"):
        board[key] = _strings(path, f"board.{key}", b.get(key, []), FLAG, "one flag")
    for inc in board["include"]:
        if not (folder / inc).is_dir():
            raise PortError(f"{path}: board.include: {inc!r} is not a folder of {folder}")
    if len(set(board["links"])) != len(board["links"]):
        raise PortError(f"{path}: board.links: a link named twice")
    script = b.get("linker_script")
    board["linker_script"] = None
    if script is not None:
        board["linker_script"] = _files(path, "board.linker_script", [script], folder)[0]
    board["linker_includes"] = _files(
        path, "board.linker_includes", b.get("linker_includes", []), folder
    )
    if board["linker_includes"] and script is None:
        raise PortError(f"{path}: board.linker_includes: without a board.linker_script")
    if (toolchain == "arm") != (script is not None):
        raise PortError(f"{path}: board.linker_script: an arm board's, and only an arm board's")

    board["variants"] = {}
    for vname, v in doc.get("variant", {}).items():
        where = f"variant.{vname}"
        _name(path, where, vname)
        if not isinstance(v, dict):
            raise PortError(f"{path}: {where}: a table")
        bad = sorted(set(v) - VARIANT_KEYS)
        if bad:
            raise PortError(f"{path}: {where}.{bad[0]}: unknown key")
        links = v.get("links", board["links"])
        links = _strings(path, f"{where}.links", links, NAME, "a link's name")
        for link in links:
            if link not in board["links"]:
                raise PortError(f"{path}: {where}.links: {link!r} is not in board.links")
        pwm_of = v.get("pwm_of")
        if pwm_of is not None and not (isinstance(pwm_of, str) and pwm_of.isidentifier()):
            raise PortError(f"{path}: {where}.pwm_of: a board's name")
        board["variants"][vname] = {
            "sources": _files(path, f"{where}.sources", v.get("sources", []), folder, ".c"),
            "pwm_of": pwm_of,
            "links": links,
        }
    default = b.get("variant")
    if default is not None and default not in board["variants"]:
        raise PortError(f"{path}: board.variant: {default!r} is not a [variant.*] table")
    board["variant"] = default

    board["size"] = None
    if "size" in doc:
        s = doc["size"]
        if "script" not in s:
            raise PortError(f"{path}: size.script: the board's size check, a file of its folder")
        board["size"] = {
            "script": _files(path, "size.script", [s["script"]], folder, ".py")[0],
            **{
                k: _integer(path, f"size.{k}", s.get(k), 1, 1 << 32, "2^32")
                for k in ("flash", "ram", "stack")
            },
        }
    board["qemu"] = None
    if "qemu" in doc:
        q = doc["qemu"]
        machine = q.get("machine")
        if not (isinstance(machine, str) and NAME.fullmatch(machine)):
            raise PortError(f"{path}: qemu.machine: the name of a QEMU machine")
        variant = q.get("variant", default)
        if variant is not None and variant not in board["variants"]:
            raise PortError(f"{path}: qemu.variant: {variant!r} is not a [variant.*] table")
        board["qemu"] = {"machine": machine, "variant": variant}
    board["flash"] = None
    if "flash" in doc:
        f = doc["flash"]
        target = f.get("openocd_target")
        device = f.get("dfu_device")
        if not (isinstance(target, str) and PATH.fullmatch(target)):
            raise PortError(f"{path}: flash.openocd_target: an openocd configuration's path")
        if not (isinstance(device, str) and re.fullmatch(r"[0-9a-f]{4}:[0-9a-f]{4}", device)):
            raise PortError(f"{path}: flash.dfu_device: a USB vendor:product, e.g. 0483:df11")
        board["flash"] = {
            "address": _integer(
                path, "flash.address", f.get("address"), 0, (1 << 32) - 1, "2^32-1"
            ),
            "openocd_target": target,
            "dfu_device": device,
        }
    _all_declared(
        path,
        folder,
        board["sources"] + [s for v in board["variants"].values() for s in v["sources"]],
    )
    return board


def load_link(path) -> dict:
    path = Path(path)
    folder = path.parent
    doc = read_toml(path)
    _tables(path, doc, LINK_KEYS, ("link",))
    li = doc["link"]
    name = _name(path, "link.name", li.get("name"))
    main = li.get("main")
    link = {
        "name": name,
        "folder": folder,
        "toml": path,
        "main": None if main is None else _files(path, "link.main", [main], folder, ".c")[0],
        "sources": _files(path, "link.sources", li.get("sources", []), folder, ".c"),
        "include": _strings(path, "link.include", li.get("include", ["."]), PATH, "a folder"),
        "needs": _strings(path, "link.needs", li.get("needs", []), NAME, "a part's name"),
    }
    for inc in link["include"]:
        if not (folder / inc).is_dir():
            raise PortError(f"{path}: link.include: {inc!r} is not a folder of {folder}")
    for need in link["needs"]:
        if need not in NEEDS:
            raise PortError(f"{path}: link.needs: {need!r} is not one of {', '.join(NEEDS)}")
    link["uses"] = {}
    for other, u in doc.get("uses", {}).items():
        where = f"uses.{other}"
        _name(path, where, other)
        if not isinstance(u, dict) or set(u) - {"sources"}:
            raise PortError(f"{path}: {where}: a table of sources")
        link["uses"][other] = _strings(
            path, f"{where}.sources", u.get("sources", []), PATH, "a path inside that link's folder"
        )
    own = link["sources"] + ([main] if main else [])
    _all_declared(path, folder, own)
    return link


def _all_declared(path: Path, folder: Path, declared: list) -> None:
    # a C file nobody declares would silently stay out of every image
    for src in sorted(folder.rglob("*.c")):
        rel = src.relative_to(folder).as_posix()
        if rel not in declared:
            raise PortError(f"{path}: {rel} is in the folder but not declared")


def load_tree(firmware: Path) -> tuple[dict, dict, list]:
    """The boards, the links and the images they declare, checked against one another."""
    boards, links = {}, {}
    for toml in sorted((firmware / "links").glob("*/link.toml")):
        link = load_link(toml)
        if link["name"] != toml.parent.name:
            raise PortError(f"{toml}: link.name: {link['name']!r} is not its folder's name")
        links[link["name"]] = link
    for toml in sorted((firmware / "boards").glob("*/board.toml")):
        board = load_board(toml)
        if board["name"] != toml.parent.name:
            raise PortError(f"{toml}: board.name: {board['name']!r} is not its folder's name")
        boards[board["name"]] = board
    for link in links.values():
        for other, sources in link["uses"].items():
            if other not in links or other == link["name"]:
                raise PortError(f"{link['toml']}: uses.{other}: not another link")
            for src in sources:
                if src not in links[other]["sources"]:
                    raise PortError(
                        f"{link['toml']}: uses.{other}.sources: {src!r} is not one of "
                        f"{other}'s link.sources"
                    )
    images = []
    folders = {}
    for board in boards.values():
        for link_name in board["links"]:
            if link_name not in links:
                raise PortError(f"{board['toml']}: board.links: no link {link_name!r}")
        for vname, v in board["variants"].items():
            if v["pwm_of"] is not None and v["pwm_of"] not in boards:
                raise PortError(
                    f"{board['toml']}: variant.{vname}.pwm_of: no board {v['pwm_of']!r}"
                )
        # the board's own image takes its first link and its default variant; every other
        # image's folder names what it adds: build/firmware/<board>[-<link>][-<variant>]/
        for i, link_name in enumerate(board["links"]):
            names = [board["variant"]] + [n for n in board["variants"] if n != board["variant"]]
            for vname in names:
                if vname is not None and link_name not in board["variants"][vname]["links"]:
                    continue
                folder = board["name"]
                if i > 0:
                    folder += f"-{link_name}"
                if vname is not None and vname != board["variant"]:
                    folder += f"-{vname}"
                if folder in folders:
                    raise PortError(
                        f"{board['toml']}: the image folder {folder!r} is also {folders[folder]}'s"
                    )
                folders[folder] = f"board {board['name']}, link {link_name}"
                images.append(_image(folder, board, links[link_name], vname, links))
    return boards, links, images


def _rel(folder: Path, names: list) -> list:
    return [(folder / n).as_posix() for n in names]


def _includes(folder: Path, dirs: list) -> list:
    return ["-I" + (folder / d).as_posix() for d in dirs]


def _image(folder: str, board: dict, link: dict, vname, links: dict) -> dict:
    variant = board["variants"].get(vname) if vname else None
    uses = [(links[o]["folder"], s) for o, s in link["uses"].items()]
    sources = _rel(board["folder"], board["sources"])
    if link["main"]:
        sources += _rel(link["folder"], [link["main"]])
    for other_folder, srcs in uses:
        sources += _rel(other_folder, srcs)
    sources += _rel(link["folder"], link["sources"])
    if variant:
        sources += _rel(board["folder"], variant["sources"])
    include = _includes(link["folder"], link["include"])
    for o in link["uses"]:
        include += _includes(links[o]["folder"], links[o]["include"])
    include += _includes(board["folder"], board["include"])
    ldflags = list(board["cpu"]) + list(board["ldflags"])
    linker = []
    if board["linker_script"]:
        bdir = board["folder"].as_posix()
        script = f"{bdir}/{board['linker_script']}"
        # its INCLUDEs are found beside it
        ldflags += [f"-L{bdir}", "-T", script, f"-Wl,-Map=$(FW_OUT)/{folder}/omnitrack-fw.map"]
        linker = [script] + _rel(board["folder"], board["linker_includes"])
    pwm_of = variant["pwm_of"] if variant else None
    return {
        "folder": folder,
        "board": board["name"],
        "link": link["name"],
        "variant": vname,
        "toolchain": board["toolchain"],
        "kind": "executable" if link["main"] else "library",
        "output": EXECUTABLE[board["toolchain"]] if link["main"] else f"libot{link['name']}.a",
        "sources": sources,
        "include": include,
        "cpu": board["cpu"],
        "cflags": board["cflags"],
        "ldflags": ldflags,
        "ldlibs": board["ldlibs"],
        "needs": link["needs"],
        "linker": linker,
        "board_toml": board["toml"].as_posix(),
        "pwm_of": None
        if pwm_of is None
        else (board["folder"].parent / pwm_of / "board.toml").as_posix(),
        "declared": [board["toml"].as_posix(), link["toml"].as_posix()]
        + [links[o]["toml"].as_posix() for o in link["uses"]],
    }


def make_fragment(boards: dict, links: dict, images: list) -> str:
    out = [
        "# ports.mk: the firmware's images, generated by scripts/gen_ports.py from",
        "# firmware/boards/*/board.toml and firmware/links/*/link.toml; do not edit.",
        "",
        f"FW_BOARDS := {' '.join(boards)}",
        f"FW_LINKS  := {' '.join(links)}",
        f"FW_PORTS  := {' '.join(i['folder'] for i in images)}",
        "",
    ]

    def var(name: str, values) -> None:
        out.append(f"{name} := {' '.join(values)}".rstrip())

    for name, b in boards.items():
        out.append(f"# board {name}: {b['toml'].as_posix()}")
        var(f"FW_BOARD_SRC_{name}", _rel(b["folder"], b["sources"]))
        var(f"FW_BOARD_INC_{name}", _includes(b["folder"], b["include"]))
        var(f"FW_BOARD_IMAGE_{name}", [f"$(FW_OUT)/{name}/{EXECUTABLE[b['toolchain']]}"])
        if b["size"]:
            var(f"FW_BOARD_SIZE_SCRIPT_{name}", _rel(b["folder"], [b["size"]["script"]]))
            for k in ("flash", "ram", "stack"):
                var(f"FW_BOARD_BUDGET_{k.upper()}_{name}", [str(b["size"][k])])
        if b["flash"]:
            var(f"FW_BOARD_FLASH_ADDRESS_{name}", [f"0x{b['flash']['address']:08x}"])
            var(f"FW_BOARD_FLASH_OPENOCD_{name}", [b["flash"]["openocd_target"]])
            var(f"FW_BOARD_FLASH_DFU_{name}", [b["flash"]["dfu_device"]])
        out.append("")
    var("FW_SIZE_BOARDS", [n for n, b in boards.items() if b["size"]])
    var("FW_FLASH_BOARDS", [n for n, b in boards.items() if b["flash"]])
    out.append("")
    for name, li in links.items():
        out.append(f"# link {name}: {li['toml'].as_posix()}")
        var(f"FW_LINK_SRC_{name}", _rel(li["folder"], li["sources"]))
        var(f"FW_LINK_MAIN_{name}", _rel(li["folder"], [li["main"]] if li["main"] else []))
        var(f"FW_LINK_INC_{name}", _includes(li["folder"], li["include"]))
        out.append("")
    for i in images:
        f = i["folder"]
        what = f"board {i['board']}, link {i['link']}"
        if i["variant"]:
            what += f", variant {i['variant']}"
        out.append(f"# build/firmware/{f}/: {what}")
        var(f"FW_PORT_BOARD_{f}", [i["board"]])
        var(f"FW_PORT_LINK_{f}", [i["link"]])
        var(f"FW_PORT_TOOLCHAIN_{f}", [i["toolchain"]])
        var(f"FW_PORT_OUTPUT_{f}", [i["output"]])
        var(f"FW_PORT_SRC_{f}", i["sources"])
        var(f"FW_PORT_INC_{f}", i["include"])
        var(f"FW_PORT_CPU_{f}", i["cpu"])
        var(f"FW_PORT_CFLAGS_{f}", i["cflags"])
        var(f"FW_PORT_LDFLAGS_{f}", i["ldflags"])
        var(f"FW_PORT_LDLIBS_{f}", i["ldlibs"])
        var(f"FW_PORT_NEEDS_{f}", i["needs"])
        var(f"FW_PORT_LINKER_{f}", i["linker"])
        var(f"FW_PORT_BOARD_TOML_{f}", [i["board_toml"]])
        var(f"FW_PORT_PWM_OF_{f}", [i["pwm_of"]] if i["pwm_of"] else [])
        var(f"FW_PORT_DECL_{f}", i["declared"])
        out.append("")
    return "\n".join(out)


def json_doc(boards: dict, images: list) -> dict:
    keys = ("board", "link", "variant", "toolchain", "kind", "output")
    doc_boards = {}
    for name, b in boards.items():
        entry = {"toolchain": b["toolchain"], "links": b["links"], "size": b["size"]}
        if b["qemu"]:
            # the image QEMU boots: the board's own link with that variant
            image = (
                next(
                    i
                    for i in images
                    if i["board"] == name
                    and i["link"] == b["links"][0]
                    and i["variant"] == b["qemu"]["variant"]
                )
                if b["links"]
                else None
            )
            entry["qemu"] = {
                "machine": b["qemu"]["machine"],
                "image": None if image is None else f"{image['folder']}/{image['output']}",
            }
        doc_boards[name] = entry
    return {
        "boards": doc_boards,
        "ports": {i["folder"]: {k: i[k] for k in keys} for i in images},
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("firmware")
    parser.add_argument("--mk", required=True)
    parser.add_argument("--json", dest="json_out")
    args = parser.parse_args(argv)
    try:
        boards, links, images = load_tree(Path(args.firmware))
    except PortError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not boards:
        print(f"error: {args.firmware}: no boards/*/board.toml", file=sys.stderr)
        return 2
    text = make_fragment(boards, links, images)
    doc = json.dumps(json_doc(boards, images), indent=2) + "\n"
    write_atomic(args.mk, text)
    if args.json_out:
        write_atomic(args.json_out, doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
