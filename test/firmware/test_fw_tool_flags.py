"""The host tools refuse a flag value that is not exactly what they take: one line naming the
flag, exit 2, nothing on stdout; nan, trailing junk and out-of-range values included."""

import subprocess

import pytest

from fw_testlib import tool

BAD = [
    ("omnitrack-fw-odom", ["--x0", "nan,0,0"]),
    ("omnitrack-fw-odom", ["--x0", "1,2"]),
    ("omnitrack-fw-odom", ["--x0", "1,2,3,4"]),
    ("omnitrack-fw-odom", ["--x0", "1e9,0,0"]),
    ("omnitrack-fw-odom", ["--window", "257"]),
    ("omnitrack-fw-odom", ["--window", "0"]),
    ("omnitrack-fw-odom", ["--bits", "16junk"]),
    ("omnitrack-fw-odom", ["--bits", "24"]),
    ("omnitrack-fw-eval", ["--u-limit", "nan"]),
    ("omnitrack-fw-eval", ["--u-limit", "1e9"]),
    ("omnitrack-fw-eval", ["--u-limit", "2x"]),
    ("omnitrack-fw-eval", ["--u-limit", "2047.001"]),
    ("omnitrack-fw-eval", ["--u-limit", "1e-9"]),  # rounds to 0 in Q11.20
]


@pytest.mark.parametrize("name, args", BAD)
def test_bad_flag_values_are_refused_in_one_line(name, args):
    res = subprocess.run(
        [str(tool(name)), *args], input="c1,c2,c3\n", capture_output=True, text=True
    )
    assert res.returncode == 2, (args, res.stdout, res.stderr)
    assert res.stdout == ""
    assert (
        res.stderr.count("\n") == 1 and res.stderr.startswith("error: ") and args[0] in res.stderr
    )


def test_good_flag_values_are_taken():
    res = subprocess.run(
        [str(tool("omnitrack-fw-odom")), "--bits", "16", "--window", "16", "--x0", "1,-2,0.5"],
        input="c1,c2,c3\n0,0,0\n",
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("limit", ["2047", "9.5367431640625e-07"])
def test_the_ends_of_the_laws_u_limit_are_taken(limit):
    """(0, 2047] in Q11.20, as the firmware's ot_control_set_limit_q20 and the scenario take it:
    2047 itself, and one LSB."""
    res = subprocess.run(
        [str(tool("omnitrack-fw-eval")), "--u-limit", limit],
        input="c1\n",
        capture_output=True,
        text=True,
    )
    assert "--u-limit" not in res.stderr, res.stderr
