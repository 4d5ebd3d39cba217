"""What a campaign reads back from its own directory, checked as hostile input: a run's
DIR/runs/ID/record.json (on resume) and DIR/runs.parquet (`campaign summary`). A damaged or
foreign one is refused in one line naming the file and the key, never counted as a run done:
a record must be the run's own (its parameters are those its name is the hash of), and a
table must have the columns and types that engine.write_parquet gives it."""

import math

from omnitrack import input_files
from omnitrack.errors import InputError
from omnitrack.messages import run_fields

STATUSES = ("ok", "failed", "timeout", "error", "lost")
RECORD_MAX_BYTES = 2**20  # a record is a few kilobytes: its parameters and metrics
RUNS_TABLE_MAX_BYTES = 2**32  # well under a kilobyte a run: a million runs fit
METRICS_DEPTH_MAX = 8  # metrics.json nests three deep


def _fail(where, key, why):
    raise InputError(f"{where}: {key}: {why}")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _leaves(where, key, value, depth=0) -> None:
    """A metric: a number, a flag, a note or none, or a list or table of them."""
    if depth > METRICS_DEPTH_MAX:
        _fail(where, key, "nested too deep")
    if isinstance(value, dict):
        for k, v in value.items():
            _leaves(where, f"{key}.{k}", v, depth + 1)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _leaves(where, f"{key}[{i}]", v, depth + 1)
    elif value is not None and not isinstance(value, (int, float, str)):
        _fail(where, key, f"not a metric's value: {value!r}")


def _metrics(where, record: dict) -> None:
    metrics = record.get("metrics")
    if metrics is None:
        if record["status"] == "ok":
            _fail(where, "metrics", "missing: a run that passed has them")
        return
    if not isinstance(metrics, dict):
        _fail(where, "metrics", "must be a table")
    _leaves(where, "metrics", metrics)
    for key in ("mean_abs_error", "max_abs_error"):
        value = metrics.get(key)
        if value is None and record["status"] == "ok":
            _fail(where, f"metrics.{key}", "missing: a run that passed has it")
        if value is not None and not (
            isinstance(value, list) and len(value) == 3 and all(_number(v) for v in value)
        ):
            _fail(where, f"metrics.{key}", "must be three numbers (x, y, theta)")


def read_record(path, run) -> dict:
    """The record of `run` (a spec.RunSpec) at `path`, checked to be that run's."""
    record = input_files.read_json(path, "run record", RECORD_MAX_BYTES)
    if not isinstance(record, dict):
        raise InputError(f"{path}: not a run record (a JSON object)")
    expected = {**run.params(), "index": run.index, "run_id": run.run_id}
    for key, value in expected.items():
        if key not in record:
            _fail(path, key, "missing")
        if record[key] != value:
            _fail(path, key, f"{record[key]!r}, not this run's {value!r}")
    for key in (
        "design",
        "design_sha256",
        "plan",
        "plan_crc32",
        *(o.name for o in run_fields.campaign_options()),
    ):
        # set only for a run that has them
        if key not in expected and record.get(key) is not None:
            _fail(path, key, f"{record[key]!r}, but this run has none")
    if record.get("status") not in STATUSES:
        _fail(path, "status", f"must be one of {', '.join(STATUSES)}, got {record.get('status')!r}")
    message = record.get("message")
    if message is not None and not isinstance(message, str):
        _fail(path, "message", f"must be a string, got {message!r}")
    lost = record.get("lost", 0)
    if isinstance(lost, bool) or not isinstance(lost, int) or lost < 0:
        _fail(path, "lost", f"must be a whole number >= 0, got {lost!r}")
    for key in ("wall_s", "cpu_s"):
        value = record.get(key)
        if value is not None and not (_number(value) and math.isfinite(value) and value >= 0):
            _fail(path, key, f"must be a number of seconds, got {value!r}")
    _metrics(path, record)
    return record


# runs.parquet's columns beside p.* (numbers) and m.* (numbers, flags, notes): name -> (kinds,
# whether a value may be missing).
_KIND = {"bool": "bool", "int": "integer", "q20": "number"}  # a run option's column
COLUMNS = {
    "run_id": ("string", False),
    "index": ("integer", False),
    "scenario": ("string", False),
    "controller": ("string", False),
    "plant": ("string", False),
    "seed": ("integer", False),
    "duration_s": ("number", True),
    "link": ("string", False),
    "design": ("string", True),
    "design_sha256": ("string", True),
    "plan": ("string", True),
    "plan_crc32": ("integer", True),
    **{o.name: (_KIND[o.type], True) for o in run_fields.campaign_options()},
    "status": ("string", False),
    "message": ("string", True),
    "lost": ("integer", True),
    "wall_s": ("number", True),
    "cpu_s": ("number", True),
}


def _kind(t) -> str | None:
    import pyarrow as pa

    if pa.types.is_null(t):
        return "null"
    if pa.types.is_boolean(t):
        return "bool"
    if pa.types.is_integer(t):
        return "integer"
    if pa.types.is_floating(t):
        return "number"
    if pa.types.is_string(t) or pa.types.is_large_string(t):
        return "string"
    return None


def _allowed(name: str) -> tuple:
    if name in COLUMNS:
        kind, _ = COLUMNS[name]
        return ("integer", "number") if kind == "number" else (kind,)
    if name.startswith("p."):
        return ("integer", "number")
    if name.startswith("m."):
        return ("integer", "number", "bool", "string")
    return ()


def read_runs_table(path) -> list:
    """The rows of a campaign's runs.parquet, its columns checked against what the engine
    writes."""
    import pyarrow.parquet as pq

    input_files.check_regular(path, "runs table", RUNS_TABLE_MAX_BYTES)
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a runs table: {exc}") from None
    names = table.schema.names
    if len(set(names)) != len(names):
        raise InputError(f"{path}: not a runs table: a column is named twice")
    for name in names:
        kind = _kind(table.schema.field(name).type)
        allowed = _allowed(name)
        if not allowed:
            _fail(path, name, "not a column of a campaign's runs table")
        if kind is None or (kind != "null" and kind not in allowed):
            _fail(path, name, f"column of {table.schema.field(name).type}, not {allowed[0]}")
    if table.num_rows == 0:
        return []
    for name, (_, nullable) in COLUMNS.items():
        if name not in names:
            _fail(path, name, "missing column")
        if not nullable and table.column(name).null_count:
            _fail(path, name, "a run without one")
    rows = table.to_pylist()
    for row in rows:
        if row["status"] not in STATUSES:
            _fail(path, "status", f"must be one of {', '.join(STATUSES)}, got {row['status']!r}")
    return rows
