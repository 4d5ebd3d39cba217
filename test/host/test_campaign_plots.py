"""The campaign's figures: which PNGs are written and at what size, which are left out when the
campaign has nothing to show in them, and the pairing of the robust and nonrobust runs of one
draw that the paired figure counts."""

import math
import subprocess
import sys

import pytest
from matplotlib.image import imread

from host_support import ROOT
from omnitrack.campaign.plots import DPI, SIZE, pairs, write_plots
from omnitrack.errors import InputError

DRAWS = 30
SCENARIOS = ("hil/scenarios/circle.toml", "hil/scenarios/square.toml")
EVERY = [
    "error_histogram.png",
    "error_vs_mass.png",
    "error_vs_resistance.png",
    "error_vs_energy.png",
    "robust_vs_nonrobust.png",
]
METRICS = (
    "m.mean_position_error_m",
    "m.max_position_error_m",
    "m.energy_uRu",
    "m.energy_electrical_J",
    "m.saturated_fraction",
    "m.diverged",
)


def nonrobust_error(index, scenario):
    return 0.002 + 1e-4 * index + 1e-3 * SCENARIOS.index(scenario)


def robust_error(index, scenario):
    # robust is lower on two draws in three
    return nonrobust_error(index, scenario) * (1.3 if index % 3 == 0 else 0.7)


def row(index, scenario, controller, error=None, status="ok"):
    if error is None:
        error = (robust_error if controller == "robust" else nonrobust_error)(index, scenario)
    return {
        "run_id": f"{index}-{scenario}-{controller}",
        "index": index,
        "scenario": scenario,
        "controller": controller,
        "status": status,
        "p.load_mass_kg": 1.0 + 0.1 * index,
        "p.armature_resistance_ohm": 2.0 + 0.05 * index,
        "p.coulomb_friction_n.0": 0.3,
        "m.mean_position_error_m": error,
        "m.max_position_error_m": 3 * error,
        # spread over three decades: the energy axis goes logarithmic
        "m.energy_uRu": 10.0 ** (index / 10),
        "m.energy_electrical_J": 5.0,
        "m.saturated_fraction": 0.01,
        "m.diverged": False,
    }


def no_metrics(r, drop=False):
    for key in METRICS:
        if drop:
            r.pop(key)
        else:
            r[key] = None
    return r


@pytest.fixture
def rows():
    """DRAWS draws x 2 scenarios x 2 controllers; on circle, draw 4's robust run timed out with
    no metrics, draw 7's nonrobust error is NaN, draw 9's robust run was lost (no metric keys at
    all) and draw 11's robust run failed with metrics; on square, draw 2's energy is infinite."""
    out = []
    circle, square = SCENARIOS
    for i in range(DRAWS):
        for s in SCENARIOS:
            for c in ("nonrobust", "robust"):
                r = row(i, s, c)
                if (i, s, c) == (4, circle, "robust"):
                    r = no_metrics(r)
                    r["status"] = "timeout"
                elif (i, s, c) == (7, circle, "nonrobust"):
                    r["m.mean_position_error_m"] = math.nan
                    r["status"] = "failed"
                elif (i, s, c) == (9, circle, "robust"):
                    r = no_metrics(r, drop=True)
                    r["status"] = "lost"
                elif (i, s, c) == (11, circle, "robust"):
                    r["status"] = "failed"
                    r["m.diverged"] = True
                elif (i, s, c) == (2, square, "nonrobust"):
                    r["m.energy_uRu"] = math.inf
                out.append(r)
    return out


def expected_pairs(scenario, dropped=()):
    return [
        (nonrobust_error(i, scenario), robust_error(i, scenario))
        for i in range(DRAWS)
        if i not in dropped
    ]


def check_png(path):
    image = imread(path)
    assert image.shape[:2] == (round(SIZE[1] * DPI), round(SIZE[0] * DPI))


def test_every_figure_is_written_as_a_png_of_the_figure_size(rows, tmp_path):
    out = tmp_path / "plots" / "campaign"  # made, parents too
    written = write_plots(rows, out)
    assert written == [out / name for name in EVERY]
    for path in written:
        check_png(path)


def test_no_temporary_file_is_left_beside_the_figures(rows, tmp_path):
    write_plots(rows, tmp_path)
    # a second campaign's figures replace the first's
    written = write_plots(rows[: len(rows) // 2], tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in written)


def test_a_parameter_the_campaign_does_not_vary_has_no_figure(rows, tmp_path):
    for r in rows:
        del r["p.load_mass_kg"]
    written = write_plots(rows, tmp_path / "no_mass")
    assert [p.name for p in written] == [n for n in EVERY if n != "error_vs_mass.png"]
    assert not (tmp_path / "no_mass" / "error_vs_mass.png").exists()

    for r in rows:
        del r["p.armature_resistance_ohm"]
    written = write_plots(rows, tmp_path / "neither")
    assert [p.name for p in written] == [
        "error_histogram.png",
        "error_vs_energy.png",
        "robust_vs_nonrobust.png",
    ]
    assert sorted(p.name for p in (tmp_path / "neither").iterdir()) == sorted(
        p.name for p in written
    )


def test_without_a_pair_there_is_no_paired_figure(rows, tmp_path):
    robust_only = [r for r in rows if r["controller"] == "robust"]
    written = write_plots(robust_only, tmp_path)
    assert "robust_vs_nonrobust.png" not in [p.name for p in written]
    assert not (tmp_path / "robust_vs_nonrobust.png").exists()
    for path in written:
        check_png(path)


def test_other_controllers_are_plotted_but_never_paired(rows, tmp_path):
    rows = rows + [row(i, SCENARIOS[0], "pid", error=0.01) for i in range(DRAWS)]
    assert pairs(rows, SCENARIOS[0]) == expected_pairs(SCENARIOS[0], dropped=(4, 7, 9))
    assert [p.name for p in write_plots(rows, tmp_path)] == EVERY


def test_pairs_are_the_two_runs_of_one_draw(rows):
    circle, square = SCENARIOS
    # draws 4 and 9 lost their robust run's metrics, draw 7 its nonrobust error
    assert pairs(rows, circle) == expected_pairs(circle, dropped=(4, 7, 9))
    assert pairs(rows, square) == expected_pairs(square)
    assert pairs(rows, "hil/scenarios/other.toml") == []
    # the count the paired figure's title gives
    lower = sum(r < n for n, r in pairs(rows, square))
    assert lower == sum(i % 3 != 0 for i in range(DRAWS))


def test_a_missing_partner_drops_the_pair(rows):
    circle = SCENARIOS[0]
    kept = [r for r in rows if not (r["index"] == 3 and r["controller"] == "robust")]
    assert pairs(kept, circle) == expected_pairs(circle, dropped=(3, 4, 7, 9))


def test_runs_of_different_draws_are_never_paired():
    circle = SCENARIOS[0]
    rows = [row(i, circle, "nonrobust") for i in (0, 2, 4)]
    rows += [row(i, circle, "robust") for i in (1, 3, 4)]
    rows += [row(5, SCENARIOS[1], "robust")]  # same draw, other scenario
    rows += [row(5, circle, "nonrobust")]
    assert pairs(rows, circle) == [(nonrobust_error(4, circle), robust_error(4, circle))]


def test_a_draw_run_twice_has_no_single_partner():
    circle = SCENARIOS[0]
    rows = [row(i, circle, c) for i in (0, 1) for c in ("nonrobust", "robust")]
    rows.append(row(1, circle, "robust", error=0.5))
    assert pairs(rows, circle) == [(nonrobust_error(0, circle), robust_error(0, circle))]


def test_no_run_with_metrics_is_an_input_error(rows, tmp_path):
    bad = [no_metrics(r) for r in rows[:4]] + [no_metrics(r, drop=True) for r in rows[4:8]]
    bad[0]["m.mean_position_error_m"] = math.nan
    bad[1]["m.mean_position_error_m"] = math.inf
    bad[2]["m.mean_position_error_m"] = True  # not a number
    for case in (bad, []):
        with pytest.raises(InputError, match="no run has metrics to plot"):
            write_plots(case, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_importing_the_module_does_not_load_matplotlib():
    code = "import sys, omnitrack.campaign.plots; print('matplotlib' in sys.modules)"
    res = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT / "host")},
        capture_output=True,
        text=True,
        check=True,
    )
    assert res.stdout.strip() == "False"
