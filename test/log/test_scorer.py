"""The scorer (omnitrack.logs.metrics over omnitrack.logs.run_record) against the reference
scorer (test/reference_scorer.py), the one that streamed a log message by message: the same
metrics, key for key, within 1e-12 relative, on a SIL log and on logs that a second sender, a
stranger, a replay, a reordering or a cut message made of it. The pairing at once and the
pairing message by message must give the same steps on every one."""

import random

import lcm
import numpy as np
import pytest
from reference_scorer import assert_same_metrics, reference_metrics

from log_support import ROOT
from omnitrack.errors import InputError
from omnitrack.hil import bench
from omnitrack.hil.scenario import design_of, load_scenario
from omnitrack.logs import metrics, run_record
from omnitrack.logs.lcmlog import LcmLog
from omnitrack.messages import lcmtypes


def both(path):
    """(ours, the reference's): the metrics dicts, or the refusals' texts."""
    out = []
    for score in (metrics.compute_metrics, reference_metrics):
        try:
            out.append(score(path, design_of=design_of))
        except InputError as exc:
            out.append(f"InputError: {exc}")
    return out


@pytest.fixture(scope="module")
def sil_log(tmp_path_factory):
    """3 s of the circle over SIL, its supervisor on: every kind of message a run scores."""
    out = tmp_path_factory.mktemp("sil")
    result = bench.run(
        bench.Request(
            scenario=load_scenario(ROOT / "hil" / "scenarios" / "circle.toml"),
            controller="robust",
            plant="changed",
            out_dir=out,
            duration_s=3.0,
            transport="sil",
            plot=False,
            keep_log=True,
        )
    )
    assert result.metrics is not None, result.message
    return out / "run.lcmlog"


def _events(path):
    return [tuple(e) for e in LcmLog(path)]


def _write(path, events):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for _, timestamp, channel, data in events:
        log.write_event(timestamp, channel, data)
    log.close()
    return path


def _kind(data, cls):
    return data[:8] == cls._get_packed_fingerprint()


def _with_session(data, session):
    """A message of ours with another session (bytes 16..24, after fingerprint and utime)."""
    return data[:16] + session.to_bytes(8, "big", signed=True) + data[24:]


def _variants(events):
    """(name, events): logs that differ from a bench's in the ways the pairing must judge."""
    t = lcmtypes.load()
    tel = [i for i, e in enumerate(events) if _kind(e[3], t.telemetry_t)]
    plant = [i for i, e in enumerate(events) if _kind(e[3], t.plant_state_t)]
    act = [i for i, e in enumerate(events) if _kind(e[3], t.actuators_t)]
    rng = random.Random(7)
    out = []
    # every step's telemetry and state sent twice (a replay): repeats, no conflicts
    doubled = []
    for e in events:
        doubled.append(e)
        if _kind(e[3], t.telemetry_t) or _kind(e[3], t.plant_state_t):
            doubled.append(e)
    out.append(("replayed", doubled))
    # a second sender: another telemetry for some steps, one byte changed
    conflicting = list(events)
    for i in sorted(rng.sample(tel, 20), reverse=True):
        e = conflicting[i]
        data = bytearray(e[3])
        data[40] ^= 0x01
        conflicting.insert(i + 1, (e[0], e[1], e[2], bytes(data)))
    out.append(("conflicting", conflicting))
    # a stranger's telemetry, states and commands: another session
    foreign = list(events)
    for i in sorted(rng.sample(tel + plant + act, 30), reverse=True):
        e = foreign[i]
        foreign.insert(i, (e[0], e[1], e[2], _with_session(e[3], 12345)))
    out.append(("foreign", foreign))
    # commands repeated, one of them changed
    commands = list(events)
    for i in sorted(rng.sample(act, 10), reverse=True):
        e = commands[i]
        data = bytearray(e[3])
        data[-1] ^= 0x01
        commands.insert(i + 1, (e[0], e[1], e[2], bytes(e[3] if i % 2 else data)))
    out.append(("commands repeated", commands))
    # steps late: a telemetry held back past the next steps' messages
    late = list(events)
    for i in sorted(rng.sample(tel[10:-10], 15), reverse=True):
        e = late.pop(i)
        late.insert(min(i + 25, len(late)), e)
    out.append(("late telemetry", late))
    # a whole step's pair after later steps have paired
    stale = list(events)
    e = stale.pop(plant[40])
    stale.insert(plant[60], e)
    out.append(("stale state", stale))
    # messages cut short or grown: malformed, on their own channels
    cut = list(events)
    for i in sorted(rng.sample(tel + plant, 12), reverse=True):
        e = cut[i]
        cut[i] = (e[0], e[1], e[2], e[3][:-3] if i % 2 else e[3] + b"\0")
    out.append(("malformed", cut))
    # the bench's message after the first steps, and a second one of another session
    first_bench = next(i for i, e in enumerate(events) if _kind(e[3], t.bench_info_t))
    late_bench = list(events)
    bench_event = late_bench.pop(first_bench)
    late_bench.insert(plant[5], bench_event)
    out.append(("bench late", late_bench))
    second = list(events)
    second.insert(
        plant[50], (0, events[plant[50]][1], bench_event[2], _with_session(bench_event[3], 99))
    )
    out.append(("second bench", second))
    out.append(("no bench", [e for i, e in enumerate(events) if i != first_bench]))
    out.append(("no steps", [e for i, e in enumerate(events) if i not in set(tel)]))
    return out


def test_the_scorer_equals_the_reference_on_a_sil_log(sil_log):
    ours, reference = both(sil_log)
    assert isinstance(ours, dict) and ours["ok"], ours
    assert_same_metrics(ours, reference)


@pytest.mark.parametrize("variant", range(11))
def test_the_scorer_equals_the_reference_on_a_log_made_hostile(tmp_path, sil_log, variant):
    name, events = _variants(_events(sil_log))[variant]
    path = _write(tmp_path / "run.lcmlog", events)
    ours, reference = both(path)
    if isinstance(reference, str):
        assert ours == reference, name
        return
    assert_same_metrics(ours, reference, name)


def _pairings(path):
    """The steps (telemetry seq, plant seq, event) of both pairings, and whether the one at once
    took the log."""
    seen = []
    real = run_record._pair_in_order
    real_at_once = run_record._pair_at_once

    def at_once(kinds):
        got = real_at_once(kinds)
        in_order = real(kinds)
        seen.append((got, in_order, kinds))
        return got

    run_record._pair_at_once = at_once
    try:
        run_record.read_run(path)
    finally:
        run_record._pair_at_once = real_at_once
    ((got, in_order, _),) = seen
    return got, in_order


def _same_pairing(a, b):
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y)
        else:
            assert x == y


def test_the_two_pairings_agree_where_the_one_at_once_applies(tmp_path, sil_log):
    got, in_order = _pairings(sil_log)
    assert got is not None  # a bench's log pairs at once
    _same_pairing(got, in_order)
    taken = 0
    for name, events in _variants(_events(sil_log)):
        got, in_order = _pairings(_write(tmp_path / f"{len(name)}.lcmlog", events))
        if got is not None:
            taken += 1
            _same_pairing(got, in_order)
    # the foreign messages after the bench's, the malformed and the late ones pair at once too
    assert taken >= 2


def test_a_log_in_memory_scores_as_the_file(sil_log):
    """read_run on the log's bytes is the file's, bit for bit."""
    data = sil_log.read_bytes()
    from_file = metrics.score(run_record.read_run(sil_log), sil_log)
    in_memory = metrics.score(run_record.read_run(sil_log, data=data), sil_log)
    assert from_file == in_memory
