"""What a campaign reads back from its directory: a damaged or foreign DIR/runs/ID/record.json
stops a resumed campaign before any run starts, and a runs.parquet of another table stops
`campaign summary`, each in one line naming the file and the key (exit 2); a task that cannot
be sent to the workers ends the campaign at once."""

import json
import threading

import pytest

from host_support import ROOT
from omnitrack import cli
from omnitrack.campaign import engine
from omnitrack.campaign.spec import load_campaign
from omnitrack.errors import InputError, RunError

CAMPAIGN = """
[campaign]
name = "records"
seed = 3
runs = 2
scenarios = ["hil/scenarios/circle.toml"]
duration_s = 1.0

[vary.load_mass_kg]
dist = "uniform"
low = 0.0
high = 40.0
"""


@pytest.fixture(autouse=True)
def _at_root(monkeypatch):
    monkeypatch.chdir(ROOT)


@pytest.fixture
def done(tmp_path):
    """A campaign whose four runs each have a record, and its folder."""
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN)
    campaign = load_campaign(path)
    out = tmp_path / "out"
    runs = campaign.expand()
    for r in runs:
        record = {
            **r.params(),
            "index": r.index,
            "run_id": r.run_id,
            "lost": 0,
            "status": "failed",
            "message": "the run diverged",
            "metrics": {"mean_abs_error": [0.1, 0.2, 0.3], "max_abs_error": [1, 2, 3]},
            "wall_s": 1.5,
            "cpu_s": 1.2,
        }
        engine.record_path(out, r).parent.mkdir(parents=True)
        engine.record_path(out, r).write_text(json.dumps(record))
    return campaign, out, runs


def test_a_campaign_whose_runs_are_all_done_reads_them_back(done):
    campaign, out, runs = done
    outcome = engine.run(campaign, out, plots=False)
    assert outcome.progress.skipped == len(runs) and outcome.progress.done == 0
    assert [row["run_id"] for row in outcome.rows] == [r.run_id for r in runs]
    assert len(engine.read_parquet(out / "runs.parquet")) == len(runs)


def _damage(record: dict, how: str):
    if how == "missing-controller":
        del record["controller"]
    elif how == "another-seed":
        record["seed"] += 1
    elif how == "ok-without-metrics":
        record.update(status="ok", metrics=None)
    elif how == "bad-status":
        record["status"] = "fine"
    elif how == "bad-metric":
        record["metrics"]["mean_abs_error"] = "small"
    elif how == "a-design-it-has-not":
        record["design"] = "gains/paper_robot_strong.toml"
    return json.dumps(record).encode()


@pytest.mark.parametrize(
    "how, cause",
    [
        ("latin-1", "not UTF-8"),
        ("cut", "not valid JSON"),
        ("nested", "nested too deep"),
        ("list", "not a run record"),
        ("missing-controller", "controller: missing"),
        ("another-seed", "seed: "),
        ("ok-without-metrics", "metrics: missing"),
        ("bad-status", "status: must be one of"),
        ("bad-metric", "metrics.mean_abs_error: must be three numbers"),
        ("a-design-it-has-not", "design: "),
        ("folder", "a directory"),
    ],
)
def test_a_damaged_record_stops_the_resume_in_one_line(done, capsys, how, cause):
    campaign, out, runs = done
    path = engine.record_path(out, runs[1])
    record = json.loads(path.read_text())
    if how == "folder":
        path.unlink()
        path.mkdir()
    else:
        raw = {
            "latin-1": b'{"status": "\xe9"}',
            "cut": path.read_bytes()[:40],
            "nested": b"[" * 100_000,
            "list": b"[1, 2]",
        }.get(how) or _damage(record, how)
        path.write_bytes(raw)
    with pytest.raises(InputError) as info:
        engine.run(campaign, out, plots=False)
    assert str(info.value).startswith(f"{path}: ") and cause in str(info.value)
    assert "\n" not in str(info.value)
    # through the command: exit 2, one line, and no worker started
    assert cli.main(["campaign", "run", str(campaign.path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {path}: "), err


def _summary(capsys, folder):
    status = cli.main(["campaign", "summary", str(folder)])
    return status, capsys.readouterr()


def test_the_summary_of_a_good_table_and_refusals_of_others(done, capsys, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    campaign, out, runs = done
    engine.run(campaign, out, plots=False)
    status, got = _summary(capsys, out)
    assert status == 0 and "robust: 2 runs" in got.out
    table = out / "runs.parquet"
    good = pq.read_table(table)
    cases = [
        (pa.table({"a": [1]}), "a: not a column"),
        (good.drop(["status"]), "status: missing column"),
        (
            good.set_column(good.schema.get_field_index("status"), "status", pa.array([1] * 4)),
            "status: column of int64",
        ),
        (
            good.set_column(good.schema.get_field_index("status"), "status", pa.array(["x"] * 4)),
            "status: must be one of",
        ),
        (good.append_column("m.nested", pa.array([[1.0]] * 4)), "m.nested: column of list"),
        (good.set_column(0, "run_id", pa.array([None] * 4, pa.string())), "run_id: a run"),
    ]
    for bad, cause in cases:
        pq.write_table(bad, table)
        status, got = _summary(capsys, out)
        assert status == 2 and got.err.count("\n") == 1, got.err
        assert got.err.startswith(f"error: {table}: ") and cause in got.err, got.err
    table.write_bytes(b"PAR1 not a table")
    status, got = _summary(capsys, out)
    assert status == 2 and "not a runs table" in got.err
    table.unlink()
    table.mkdir()
    status, got = _summary(capsys, out)
    assert status == 2 and "a directory" in got.err


class _Client:
    def __init__(self):
        self.sent = []

    def submit(self, fn, *args, **kw):
        self.sent.append((fn, args, kw))
        return "future"


def test_a_task_that_cannot_be_sent_ends_the_campaign_at_once():
    client = _Client()
    assert engine.send(client, "run-a-0", ({"x": 1}, "d", "c", {}, 60.0), 5000) == "future"
    # msgpack packs no integer beyond 64 bits, nor one below -2^63: the scheduler only logs it
    for priority in (2**64, 2**63 + 1):
        with pytest.raises(RunError, match="cannot send run-b-0 to the workers: OverflowError"):
            engine.send(client, "run-b-0", ({"x": 1}, "d", "c", {}, 60.0), priority)
    with pytest.raises(RunError, match="cannot send run-c-0"):
        engine.send(client, "run-c-0", ({"x": threading.Lock()},), 1)  # no pickle has it
    assert len(client.sent) == 1
