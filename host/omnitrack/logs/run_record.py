"""The arrays of one bench run: the firmware's telemetry and the plant's true state of each step,
paired by seq, with what else the score needs (the bench's message, the supervisor's unsolicited
commands, and the messages that make a run not ok), read from an LCM log in one pass.

Messages are told apart by their type's fingerprint, on any channel. Before the bench's own
message only the plant's first state comes; a message of another session than the bench's is
foreign wherever it is. Of two
messages of one kind for one step, the first counts and the second is a repeat, or, if its bytes
differ, a conflict (a second sender). A log as the bench writes it, one message of each kind per
step, pairs with array operations (`_pair_at_once`); any other log goes message by message
(`_pair_in_order`), with the same rules and results.
"""

import dataclasses
from typing import Any

import numpy as np

from omnitrack.errors import InputError
from omnitrack.logs.lcmlog import LcmLog
from omnitrack.logs.log_head import prefix_of
from omnitrack.logs.malformed import Malformed
from omnitrack.messages import lcmtypes, protocol
from omnitrack.messages.registry import MessageType

WINDOW = 4096  # steps whose first messages are kept to tell a repeat from a second sender
TEL, PLANT, BENCH, ACT = range(4)


@dataclasses.dataclass
class RunRecord:
    info: Any  # bench_info_t, or None
    telemetry: np.ndarray  # telemetry_t records of each step, in the order the steps paired
    plant: np.ndarray  # plant_state_t records of the same steps
    utime: np.ndarray  # the logger's receive time of the later of each step's two, us
    final_plant: Any  # the plant_state_t record with the highest seq (np.record), or None
    unsolicited: np.ndarray  # the supervisor's actuators_t between samples (seq -1), in order
    foreign: int  # messages of another session
    conflicts: int  # second messages for a step whose bytes differ from the first's
    malformed: Malformed  # bodies that are not one message of their fingerprint's type
    info_first: bool  # whether the bench's message came before the first step paired
    types: object  # the lcm-gen module
    events: object = None  # the log read (lcmlog.LcmLog: truncated_at, warning()), if any
    # The bench's session's own, whatever was paired: the first plant_state_t and the first
    # actuators_t (seq >= 0) of each step, in seq order (logs/replay.py scores and checks them).
    states: Any = None
    commands: Any = None
    recorded: Any = None  # a replayed run's RunRecord as the log has it; None: this is it
    prefix: str | None = None  # the run's channel prefix: its bench_info_t's channel less BENCH


@dataclasses.dataclass
class _Kinds:
    """The well-formed messages of each kind, and the event number of each."""

    tel: np.ndarray
    plant: np.ndarray
    act: np.ndarray
    benches: list  # decoded bench_info_t
    at: list  # per kind (TEL, PLANT, BENCH, ACT): the event numbers of its messages


def read_run(path, data=None) -> RunRecord:
    """The run recorded in the log at `path` (or in the log bytes `data`, named by `path`)."""
    log = LcmLog(path, data=data)
    t = lcmtypes.load()
    everything = np.arange(log.events)
    fingerprints = log.fingerprints(everything)
    malformed = Malformed(log.path)
    recs, at, benches = {}, [None] * 4, []
    for kind, cls in ((TEL, t.telemetry_t), (PLANT, t.plant_state_t), (ACT, t.actuators_t)):
        which = np.flatnonzero(fingerprints == fingerprint(cls))
        records, ok = log.fixed(which, cls)
        _count_malformed(log, malformed, which[~ok])
        recs[kind], at[kind] = records, which[ok]
    which = np.flatnonzero(fingerprints == fingerprint(t.bench_info_t))
    bench_type = MessageType(t.bench_info_t)
    ok = np.zeros(len(which), dtype=bool)
    for j, i in enumerate(which.tolist()):
        try:
            benches.append(bench_type.decode(log.data(i)))
            ok[j] = True
        except ValueError:  # registry.MalformedMessage
            pass
    _count_malformed(log, malformed, which[~ok])
    at[BENCH] = which[ok]
    kinds = _Kinds(recs[TEL], recs[PLANT], recs[ACT], benches, at)
    paired = _pair_at_once(kinds) or _pair_in_order(kinds)
    t_rows, p_rows, done_at, foreign, conflicts, unsolicited, final, info_first = paired
    info = benches[0] if benches else None
    own = None if info is None else info.session
    prefix = None if info is None else prefix_of(log.channels[log.channel_id[which[ok][0]]])
    return RunRecord(
        info=info,
        telemetry=rows_of(kinds.tel, t_rows),
        plant=rows_of(kinds.plant, p_rows),
        utime=log.timestamps(done_at) if len(done_at) else np.zeros(0, dtype=np.int64),
        final_plant=None if final is None else kinds.plant.view(np.recarray)[final],
        unsolicited=kinds.act[unsolicited],
        foreign=foreign,
        conflicts=conflicts,
        malformed=malformed,
        info_first=info_first,
        types=t,
        events=log,
        prefix=prefix,
        states=_own_firsts(kinds.plant, own),
        commands=_own_firsts(kinds.act, own),
    )


def _own_firsts(records: np.ndarray, session) -> np.ndarray:
    """The first record of the session for each seq >= 0, in seq order."""
    if session is None:
        return records[:0]
    return first_of_each_step(records, records["session"] == session)


def first_of_each_step(records: np.ndarray, own: np.ndarray | None = None) -> np.ndarray:
    """The first record for each seq >= 0, in seq order, of those `own` marks (default: all);
    without a copy where they are one a step, in order (a bench's log, a replay)."""
    seq = records["seq"]
    mine = np.ones(len(seq), dtype=bool) if own is None else own
    if len(seq) and seq[0] >= 0 and bool(np.all(mine)) and bool(np.all(seq[1:] > seq[:-1])):
        return records
    keep = np.flatnonzero(mine & (seq >= 0))
    _, first = np.unique(seq[keep], return_index=True)
    return records[keep[first]]


def rows_of(records: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """records[rows], without a copy where rows run on one by one (a bench's log)."""
    if len(rows) and int(rows[-1]) - int(rows[0]) == len(rows) - 1 and np.all(np.diff(rows) == 1):
        return records[int(rows[0]) : int(rows[0]) + len(rows)]
    return records[rows]


def fingerprint(cls) -> np.uint64:
    return np.uint64(int.from_bytes(cls._get_packed_fingerprint(), "big"))


def _count_malformed(log, malformed: Malformed, which: np.ndarray) -> None:
    ids, counts = np.unique(log.channel_id[which], return_counts=True)
    for c, n in zip(ids.tolist(), counts.tolist()):
        malformed.add(log.channels[c], n)


def _unsolicited_and_foreign(k: _Kinds, bench_at: int, session: int):
    """Of the actuators_t: the foreign ones (after the bench's message, another session), the
    unsolicited ones (seq -1) of the others, and the rest."""
    act = k.act
    foreign = act["session"] != session  # before the bench's message too
    unsolicited = ~foreign & (act["seq"] == protocol.ACTUATORS_UNSOLICITED_SEQ)
    return foreign, unsolicited, ~foreign & ~unsolicited


def _distinct(seqs: np.ndarray) -> bool:
    """Whether no number repeats: at once for numbers that rise, as a bench's steps do."""
    return bool(np.all(seqs[1:] > seqs[:-1])) or len(np.unique(seqs)) == len(seqs)


def _pair_at_once(k: _Kinds):
    """The pairing of a log with one telemetry and one state per step, all of the bench's
    session, each step's pair complete before a later step's first message: with array
    operations. None for any other log."""
    if not k.benches:
        return None
    session = k.benches[0].session
    bench_at = int(k.at[BENCH][0])
    if any(b.session != session for b in k.benches[1:]):
        return None
    tel, plant = k.tel, k.plant
    if not (np.all(tel["session"] == session) and np.all(plant["session"] == session)):
        return None
    tseq, pseq = tel["seq"].astype(np.int64), plant["seq"].astype(np.int64)
    if not (_distinct(tseq) and _distinct(pseq)):
        return None
    foreign, unsolicited, rest = _unsolicited_and_foreign(k, bench_at, session)
    aseq = k.act["seq"][rest]
    if not _distinct(aseq):
        return None  # repeated commands: judged one by one
    seqs, t_rows, p_rows = np.intersect1d(tseq, pseq, assume_unique=True, return_indices=True)
    t_at, p_at = k.at[TEL][t_rows], k.at[PLANT][p_rows]
    first, done = np.minimum(t_at, p_at), np.maximum(t_at, p_at)
    # Step s waits for its second message only if no later step had paired before its first
    # (in seq order: the least completion of the steps above each one must come after it).
    later_done = np.minimum.accumulate(done[::-1])[::-1]
    if len(seqs) > 1 and not np.all(first[:-1] < later_done[1:]):
        return None
    order = np.argsort(done, kind="stable")
    final = int(np.argmax(pseq)) if len(pseq) else None
    info_first = len(done) == 0 or int(done[order[0]]) > bench_at
    return (
        t_rows[order],
        p_rows[order],
        done[order],
        int(foreign.sum()),
        0,
        np.flatnonzero(unsolicited),
        final,
        info_first,
    )


def _pair_in_order(k: _Kinds):
    """The pairing of any log, message by message in log order."""
    events = [(int(a), kind, row) for kind in range(4) for row, a in enumerate(k.at[kind].tolist())]
    events.sort()
    columns = {
        TEL: (k.tel["seq"].tolist(), k.tel["session"].tolist(), k.tel),
        PLANT: (k.plant["seq"].tolist(), k.plant["session"].tolist(), k.plant),
        ACT: (k.act["seq"].tolist(), k.act["session"].tolist(), k.act),
    }
    unsolicited_seq = protocol.ACTUATORS_UNSOLICITED_SEQ
    session = None  # the bench's, once its message is read
    # Its session tells a foreign message wherever it is in the log: a forger's before the
    # bench's message is no second sender for the steps that follow.
    own = k.benches[0].session if k.benches else None
    info_first = None  # whether it was read before the first step paired
    pending: dict[int, dict[int, int]] = {TEL: {}, PLANT: {}}
    first: dict[int, dict[int, bytes]] = {TEL: {}, PLANT: {}, ACT: {}}
    paired_max = -1
    steps: list[tuple[int, int, int]] = []
    unsolicited: list[int] = []
    foreign = conflicts = 0
    final = final_seq = None
    for at, kind, row in events:
        if kind == BENCH:
            s = k.benches[row].session
            if session is None:
                session = s
            elif s != session:
                foreign += 1
            continue
        seqs, sessions, records = columns[kind]
        seq = seqs[row]
        if own is not None and sessions[row] != own:
            foreign += 1
            continue
        if kind == ACT and seq == unsolicited_seq:
            unsolicited.append(row)
            continue
        seen, body = first[kind], records[row].tobytes()
        if seq in seen:
            conflicts += seen[seq] != body
            continue
        seen[seq] = body
        seen.pop(seq - WINDOW, None)  # steps come in order: forget the old ones
        if kind == ACT:
            continue
        if kind == PLANT and (final_seq is None or seq > final_seq):
            final, final_seq = row, seq
        other = PLANT if kind == TEL else TEL
        if seq in pending[other]:
            other_row = pending[other].pop(seq)
            t_row, p_row = (row, other_row) if kind == TEL else (other_row, row)
            paired_max = max(paired_max, seq)
            if session is not None and columns[PLANT][1][p_row] != session:
                foreign += 1  # a state that preceded the bench's message
                continue
            if info_first is None:
                info_first = session is not None
            steps.append((t_row, p_row, at))
        elif seq not in pending[kind] and seq > paired_max:
            pending[kind][seq] = row
    rows = np.array(steps, dtype=np.int64).reshape(-1, 3)
    return (
        rows[:, 0],
        rows[:, 1],
        rows[:, 2],
        foreign,
        conflicts,
        np.array(unsolicited, dtype=np.int64),
        final,
        info_first is not False,
    )


def require_info(run: RunRecord, path) -> Any:
    """The run's bench_info_t; InputError for a log without one before its first step."""
    if run.info is None:
        if len(run.telemetry):
            raise InputError(f"{path}: no bench_info_t before the first step")
        raise InputError(f"{path}: not a bench log: no bench_info_t")
    if not run.info_first:
        raise InputError(f"{path}: no bench_info_t before the first step")
    return run.info
