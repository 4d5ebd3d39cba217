"""`omnitrack hil table5`: the four changed-plant runs, measured values beside the paper's."""

import json

from hil_support import hil_cli


def test_table5_writes_the_measured_errors_beside_the_papers(tmp_path, firmware):
    proc = hil_cli(
        "table5", "--out", tmp_path, "--duration", "2", "--firmware", firmware, "--quiet"
    )
    assert proc.returncode == 0, proc.stderr
    table = json.loads((tmp_path / "table5.json").read_text())
    runs = {(r["scenario"], r["controller"]): r for r in table["runs"]}
    assert set(runs) == {
        (s, c) for s in ("rose-paper", "astroid-paper") for c in ("robust", "nonrobust")
    }
    assert runs["rose-paper", "robust"]["paper_mean_abs_error"] == [0.0066, 0.0068, 0.0314]
    assert runs["astroid-paper", "nonrobust"]["paper_mean_abs_error"] == [0.13, 0.16, 0.69]
    md = (tmp_path / "table5.md").read_text()
    for r in runs.values():
        assert r["plant"] == "changed" and r["ok"]
        measured = json.loads(open(r["metrics"]).read())
        assert r["mean_abs_error"] == measured["mean_abs_error"]
        assert r["energy_uRu"] == measured["energy_uRu"] > 0
        assert r["energy_electrical_J"] == measured["energy_electrical_J"] > 0
        for v in r["mean_abs_error"] + r["paper_mean_abs_error"]:
            assert f"{v:.4g}" in md


def test_table5_names_the_gains_compiled_into_the_firmware(tmp_path):
    from omnitrack.hil import paths, table5

    assert table5._compiled_gains(paths.FIRMWARE_BIN) == "gains/paper_robot.toml"
    stranger = tmp_path / "fw"
    stranger.write_bytes(b"\x7fELF no robot file's hash in here")
    assert table5._compiled_gains(stranger) == "unknown"
