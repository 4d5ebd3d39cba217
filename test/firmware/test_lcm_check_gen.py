"""The generated shape check of the LCM messages (scripts/gen_lcm_check.py): the build's header
is what the sources give, its fingerprints are lcm-gen's, the path bounds are protocol.toml's,
and a source the check cannot cover is refused in one line, with nothing written."""

import re
import subprocess
import sys

from fw_testlib import ROOT
from omnitrack.messages import lcmtypes

GENERATOR = ROOT / "scripts" / "gen_lcm_check.py"
PROTOCOL = ROOT / "hil" / "msg" / "protocol.toml"
# the committed types, then those the run interface completes (build/gen/msg), as make lists them
MESSAGES = sorted((ROOT / "hil" / "msg").glob("*.lcm")) + sorted(
    (ROOT / "build" / "gen" / "msg").glob("*.lcm")
)
BUILT = ROOT / "build" / "gen" / "include" / "ot_lcm_check.h"


def generate(out, *types, protocol=PROTOCOL):
    return subprocess.run(
        [sys.executable, str(GENERATOR), str(protocol), *map(str, types), "--c", str(out)],
        capture_output=True,
        text=True,
    )


def test_the_built_header_is_what_the_sources_give(tmp_path):
    res = generate(tmp_path / "c.h", *MESSAGES)
    assert res.returncode == 0, res.stderr
    assert BUILT.read_text() == (tmp_path / "c.h").read_text()


def test_every_type_is_checked_under_lcm_gens_fingerprint():
    text = BUILT.read_text()
    found = dict(re.findall(r"#define OT_LCM_FINGERPRINT_(\w+) 0x([0-9a-f]{16})ull", text))
    types = lcmtypes.load()
    assert sorted(found) == sorted(p.stem for p in MESSAGES)
    for name, fp in found.items():
        assert getattr(types, name)._get_packed_fingerprint() == bytes.fromhex(fp), name
        assert f"static inline int ot_lcm_check_{name}(const void *buf, size_t len)" in text


def test_the_path_counts_are_bounded_by_protocol_toml():
    text = BUILT.read_text()
    for name, field in (("path_t", "n_segments"), ("bench_info_t", "path_segments")):
        body = text.split(f"ot_lcm_check_{name}(const void *buf")[1].split("\n}\n")[0]
        assert f"ot_lcm_count(&c, 4u, (int64_t)OT_PATH_MAX_SEGMENTS, &count_{field})" in body, name


def test_sources_it_cannot_cover_are_refused(tmp_path):
    cases = {
        "a nested type": "package p; struct a_t { int32_t n; b_t x[n]; }",
        "a length declared after its array": "package p; struct a_t { int32_t x[n]; int32_t n; }",
        "a length that is no integer": "package p; struct a_t { double n; int32_t x[n]; }",
        "no package": "struct a_t { int32_t n; }",
        "cut short": "package p; struct a_t { int32_t n;",
    }
    for why, text in cases.items():
        src = tmp_path / "a_t.lcm"
        src.write_text(text)
        out = tmp_path / "out.h"
        res = generate(out, src)
        assert res.returncode == 2, why
        assert res.stderr.count("\n") == 1 and res.stderr.startswith("error: "), (why, res.stderr)
        assert not out.exists(), why
    # the bounds name types of hil/msg: without path_t they name no field
    res = generate(tmp_path / "out.h", ROOT / "hil" / "msg" / "sensors_t.lcm")
    assert res.returncode == 2 and "BOUNDS: path_t.n_segments" in res.stderr, res.stderr
