"""The run interface, hil/msg/run.toml: every carrier the build generates agrees with it, the bench
carries every option end to end, and a schema the generator cannot honour is refused in one
line with exit status 2."""

import argparse
import subprocess
import sys
import tomllib

import cantools
import pytest

from host_support import ROOT
from omnitrack.errors import InputError
from omnitrack.messages import run_fields
from omnitrack.messages.can_frames import Encoder

SCHEMA = ROOT / "hil" / "msg" / "run.toml"
GENERATOR = ROOT / "scripts" / "gen_run_fields.py"
GEN = ROOT / "build" / "gen"
FIELDS = tomllib.loads(SCHEMA.read_text())["field"]


def _generate(*args, cwd=None):
    return subprocess.run(
        [sys.executable, str(GENERATOR), *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
    )


def test_the_docs_table_is_the_schemas():
    res = _generate(SCHEMA, "--doc", ROOT / "docs" / "interfaces.md", "--check")
    assert res.returncode == 0, res.stderr


def test_a_stale_docs_table_is_found(tmp_path):
    doc = tmp_path / "interfaces.md"
    text = (ROOT / "docs" / "interfaces.md").read_text()
    doc.write_text(text.replace("| `time_scaling` | option |", "| `time_scaling` | core |"))
    res = _generate(SCHEMA, "--doc", doc, "--check")
    assert res.returncode == 1 and "stale" in res.stderr


def test_the_dbc_carries_every_field_where_the_schema_puts_it():
    db = cantools.database.load_file(str(GEN / "can" / "omnitrack.dbc"), strict=True)
    template = cantools.database.load_file(str(ROOT / "hil" / "msg" / "omnitrack.dbc"))
    declared = set()
    for f in FIELDS:
        for s in f.get("can", []):
            sig = db.get_message_by_name(s["frame"]).get_signal_by_name(s.get("signal", f["name"]))
            assert (sig.start, sig.length, sig.is_signed) == (
                s["start"],
                s["bits"],
                s.get("signed", False),
            )
            declared.add((s["frame"], sig.name))
    # every other signal is the template's, unchanged
    for m in db.messages:
        kept = {s.name for s in template.get_message_by_name(m.name).signals}
        assert {s.name for s in m.signals} == kept | {n for fr, n in declared if fr == m.name}


def test_run_control_t_has_every_field_in_the_schemas_order():
    from omnitrack.messages import lcmtypes

    types = lcmtypes.load()
    slots = list(types.run_control_t.__slots__)
    assert slots[4:] == [f["name"] for f in FIELDS]
    info = list(types.bench_info_t.__slots__)
    assert all(o.name in info for o in run_fields.OPTIONS if o.log)


def test_every_option_has_a_validator_and_an_option_that_round_trip():
    parser = argparse.ArgumentParser()
    run_fields.add_arguments(parser, "test")
    for o in run_fields.OPTIONS:
        other = (not o.default) if o.type == "bool" else o.range[1]
        args = parser.parse_args(run_fields.to_argv({o.name: other}))
        assert run_fields.from_args(args) == {o.name: other}
        with pytest.raises(InputError, match=o.name):
            run_fields.check({o.name: "x"}, "run")
    assert run_fields.from_args(parser.parse_args([])) == {}


def test_every_option_travels_in_its_can_signal():
    db = cantools.database.load_file(str(GEN / "can" / "omnitrack.dbc"))
    for o in run_fields.OPTIONS:
        other = (not o.default) if o.type == "bool" else o.range[1]
        frames = Encoder().configuration(
            robust=True,
            trajectory=2,
            t0_s=40.0,
            start_s=0.0,
            u_limit=1.0,
            x0=(0.0, 0.0, 0.0),
            tag=1,
            where="test",
            options={o.name: other},
        )
        ids = {
            db.get_message_by_name(n).frame_id: n
            for n in ("CONFIG_A", "CONFIG_B", "CONFIG_C", "CONFIG_D")
        }
        decoded = {}
        for fid, data in frames:
            if (fid & 0x1F) in ids:
                decoded.update(db.decode_message(fid & 0x1F, data, scaling=False))
        assert decoded[o.name] == o.wire(other)


def _refused(tmp_path, edit, cause, *outputs):
    """The schema with one edit is refused in one line naming `cause`, and nothing is written."""
    text = SCHEMA.read_text()
    assert edit[0] in text
    bad = tmp_path / "run.toml"
    bad.write_text(text.replace(edit[0], edit[1], 1))
    res = _generate(bad, *outputs)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and cause in lines[0], res.stderr
    assert list(tmp_path.iterdir()) == [bad]


@pytest.mark.parametrize(
    "edit, cause",
    [
        (
            ("start = 9, bits = 1 }]\nscenario", "start = 8, bits = 1 }]\nscenario"),
            "overlaps CONFIG_A.robust",
        ),
        (("default = false\n", ""), "default is true or false"),
        (('kind = "option"', 'kind = "optional"'), "kind must be one of"),
        (('name = "steps"', 'name = "robust"'), "declared twice"),
        (
            ("start = 9, bits = 1 }]\nscenario", "start = 60, bits = 1 }]\nscenario"),
            "overlaps CONFIG_A.crc",
        ),
        (("campaign = true\n", "campaign = 1\n"), "campaign must be true or false"),
        (
            ('[[field]]\nname = "robust"', '[[field]]\ncolour = 1\nname = "robust"'),
            "unknown key 'colour'",
        ),
    ],
)
def test_a_schema_the_generator_cannot_honour_is_refused(tmp_path, edit, cause):
    dbc = ROOT / "hil" / "msg" / "omnitrack.dbc"
    _refused(tmp_path, edit, cause, "--dbc", dbc, tmp_path / "o.dbc", "--c", tmp_path / "h.h")


def test_the_schema_is_one_home_for_each_option():
    """No source but the schema's readers spells an option's scenario key or CLI flag."""
    for o in run_fields.OPTIONS:
        flag = f'"--{o.cli}"'
        for path in (ROOT / "host" / "omnitrack").rglob("*.py"):
            assert flag not in path.read_text(), f"{path} spells {flag}"


PARAMS = tomllib.loads(SCHEMA.read_text())["plant"]


def test_the_plants_defaults_are_the_paper_robots():
    """Where a robot file gives a parameter, the plant's default is the paper's robot's value, so
    a run that sets nothing runs the robot of gains/paper_robot.toml."""
    robot = tomllib.loads((ROOT / "gains" / "paper_robot.toml").read_text())
    given = 0
    for p in PARAMS:
        if "robot" in p:
            table, key = p["robot"]["key"].split(".")
            assert robot[table][key] == p["default"], p["name"]
            given += 1
    assert given == 16


def test_the_tools_take_what_the_plant_takes():
    from omnitrack.campaign.spec import VARIABLE
    from omnitrack.design import ranges
    from omnitrack.hil.plant_sets import PLANT_ONLY_KEYS, ROBOT_KEYS

    ranged = {p["name"] for p in PARAMS if "range" in p}
    assert set(ranges.PLANT) == ranged
    assert set(ROBOT_KEYS) == {p["name"] for p in PARAMS if "robot" in p}
    assert set(PLANT_ONLY_KEYS) == {p["name"] for p in PARAMS if p.get("set")}
    assert set(VARIABLE) == {p["name"] for p in PARAMS if p.get("vary")}
    assert PLANT_ONLY_KEYS["coulomb_friction_n"] == 3
    header = (GEN / "include" / "plant_params.hpp").read_text()
    for p in PARAMS:
        assert f"X({p['type']}, {p['name']}, {p['check']})" in header


@pytest.mark.parametrize(
    "edit, cause",
    [
        (("range = [0.01, 1e4]", "range = [0.0, 1e4]"), "reaches values the plant refuses"),
        (('check = "positive"\ndoc = "M', 'check = "at_least_one"\ndoc = "M'), "a real's check is"),
        (("default = 40.0", 'default = "heavy"'), "default is no real"),
        (('name = "load_mass_kg"', 'name = "mass_kg"'), "declared twice"),
        (
            ("range = [0.0, 1e6]\nset = true\nvary = true", "set = true\nvary = true"),
            "needs the range",
        ),
    ],
)
def test_a_plant_parameter_the_plant_cannot_take_is_refused(tmp_path, edit, cause):
    _refused(tmp_path, edit, cause, "--plant-hpp", tmp_path / "p.hpp")
