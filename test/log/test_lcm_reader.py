"""omnitrack's LCM log reader (omnitrack.logs.lcmlog) against lcm's own (lcm_reference.py): the
same events in the same order, the same place and cause where a log stops, on sound logs, on
logs of a SIL run, and on every bit of a small log's first 4 kB flipped and every cut of it;
and `log info`'s vectorised statistics equal to a pass message by message over lcm's reader.
No byte of a log ends in anything but its events or one of the two refusals."""

import numpy as np
import pytest

from lcm_reference import LcmEvents
from log_support import ROOT, write_log
from omnitrack.errors import DamagedLogError, InputError
from omnitrack.hil import bench
from omnitrack.hil.scenario import load_scenario
from omnitrack.logs import info
from omnitrack.logs.lcmlog import LcmLog
from omnitrack.messages import lcmtypes
from omnitrack.messages.registry import decode_exact

FLIPPED_BYTES = 4096
REFERENCE_EVERY = 16  # variants read by lcm too: lcm's reader needs a file, and takes longer


def _ours(path, data=None):
    """(events, truncated_at, why), or the refusal's class and text."""
    try:
        log = LcmLog(path, data)
        return [tuple(e) for e in log], log.truncated_at, log.why
    except (InputError, DamagedLogError) as exc:
        return type(exc), str(exc)


def _reference(path):
    try:
        events = LcmEvents(path)
        got = [(e.eventnum, e.timestamp, e.channel, e.data) for e in events]
        return got, events.truncated_at, events.why
    except (InputError, DamagedLogError) as exc:
        return type(exc), str(exc)


@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("small") / "small.lcmlog"
    write_log(path, steps=10, skip=(3,), reorder=(5,), unknown=True)
    assert path.stat().st_size > FLIPPED_BYTES
    return path


@pytest.fixture(scope="module")
def sil_log(tmp_path_factory):
    """2 s of the circle over SIL: every channel a bench run logs."""
    out = tmp_path_factory.mktemp("sil")
    result = bench.run(
        bench.Request(
            scenario=load_scenario(ROOT / "hil" / "scenarios" / "circle.toml"),
            controller="robust",
            plant="changed",
            out_dir=out,
            duration_s=2.0,
            transport="sil",
            plot=False,
            keep_log=True,
        )
    )
    assert result.metrics is not None, result.message
    return out / "run.lcmlog"


def test_the_events_are_lcms_on_sound_logs(tmp_path, small_log, sil_log):
    logs = [small_log, sil_log, write_log(tmp_path / "one.lcmlog", steps=1)]
    for path in logs:
        ours, ref = _ours(path), _reference(path)
        assert ours[1:] == ref[1:] == (None, None), path
        assert ours[0] == ref[0], path
        assert len(ours[0]) > 0


def test_log_info_equals_a_pass_message_by_message(small_log, sil_log):
    for path in (small_log, sil_log):
        assert info.as_dict(*info.log_info(path)) == info.as_dict(*info.log_info_streamed(path))


def _same_as_lcm(tmp_path, variants):
    """Every variant (bytes) read by ours; every REFERENCE_EVERY-th, and each one that ours
    refuses or cuts short, by lcm's reader too, from a file: the two must agree. Returns how
    many ours refused."""
    path = tmp_path / "variant.lcmlog"
    refused = 0
    for k, data in enumerate(variants):
        ours = _ours(path, data)
        sound = isinstance(ours[0], list) and ours[1] is None
        refused += not isinstance(ours[0], list)
        if k % REFERENCE_EVERY == 0 or not sound:
            path.write_bytes(data)
            assert ours == _reference(path), k
    return refused


def test_every_cut_of_a_small_log_reads_as_lcm_reads_it(tmp_path, small_log):
    data = small_log.read_bytes()
    _same_as_lcm(tmp_path, (data[:n] for n in range(1, len(data) + 1)))


def test_every_bit_flipped_in_the_first_4_kb_reads_as_lcm_reads_it(tmp_path, small_log):
    data = small_log.read_bytes()

    def flipped():
        for bit in range(8 * FLIPPED_BYTES):
            variant = bytearray(data)
            variant[bit // 8] ^= 1 << (bit % 8)
            yield bytes(variant)

    refused = _same_as_lcm(tmp_path, flipped())
    # the first event's header bytes refuse the log; most flips land in bodies
    assert 0 < refused < 8 * FLIPPED_BYTES // 4


def test_fixed_size_messages_gather_as_lcm_gen_decodes_them(sil_log):
    log, types = LcmLog(sil_log), lcmtypes.load()
    which = np.flatnonzero(
        log.channel_id == next(i for i, c in enumerate(log.channels) if c.endswith("_TELEMETRY"))
    )
    rows, ok = log.fixed(which, types.telemetry_t)
    assert ok.all() and len(rows) == len(which) > 1000
    for row, i in zip(rows, which.tolist()):
        msg = decode_exact(types.telemetry_t, log.data(i))
        assert (row["seq"], row["utime"]) == (msg.seq, msg.utime)
        assert row["x_d"].tolist() == list(msg.x_d) and row["u"].tolist() == list(msg.u)


def _both_walks(data: bytes):
    """The compiled walk and the numpy one of the same bytes, as comparable tuples."""
    from omnitrack.logs import headers, native

    def fields(w):
        arrays = (w.starts, w.channel_lens, w.data_lens)
        return (w.events, w.end, w.size, w.why, w.last, w.lcm_drops_last, *map(list, arrays))

    compiled = headers.walk_mapped(data)
    library = native.library
    try:
        native.library = lambda: None  # the numpy walk
        plain = headers.walk_mapped(data)
    finally:
        native.library = library
    return compiled, plain, fields(compiled), fields(plain)


def test_the_compiled_walk_is_built_and_walks_as_the_numpy_one(small_log, sil_log):
    """The checkout's build carries the compiled walk; on every cut of a small log, every bit of
    its first 4 kB flipped and a SIL run's log, it finds what the numpy walk finds, and numbers
    the channels, reads the event numbers, timestamps and data heads as the file holds them."""
    from omnitrack.logs import native

    assert native.library() is not None, "make builds build/host/libomnitrack_logs.so"
    data = small_log.read_bytes()
    variants = [data[:n] for n in range(0, len(data) + 1)]
    for bit in range(8 * FLIPPED_BYTES):
        variant = bytearray(data)
        variant[bit // 8] ^= 1 << (bit % 8)
        variants.append(bytes(variant))
    variants.append(sil_log.read_bytes())
    for k, v in enumerate(variants):
        if len(v) < 28:
            continue  # no header: neither walk starts
        compiled, plain, a, b = _both_walks(v)
        assert a == b, k
        u8 = np.frombuffer(v, dtype=np.uint8)
        for i, at in enumerate(compiled.starts.tolist()):
            assert compiled.eventnums[i] == int.from_bytes(v[at + 4 : at + 12], "big", signed=True)
            assert compiled.utimes[i] == int.from_bytes(v[at + 12 : at + 20], "big", signed=True)
            body = at + 28 + int(compiled.channel_lens[i])
            head = v[body : body + min(32, int(compiled.data_lens[i]))]
            assert bytes(compiled.heads[i]) == head + bytes(32 - len(head))
            if i > 200:
                break  # the first events of each variant: the rest is the same loop
        del u8
        try:
            ours = LcmLog("variant", v) if compiled.events else None
        except DamagedLogError:
            ours = None  # a first channel name that is not UTF-8: refused, as lcm's reader does
        if ours is not None:
            names = [
                bytes(v[s + 28 : s + 28 + c])
                for s, c in zip(plain.starts.tolist(), plain.channel_lens.tolist())
            ]
            ids = {n: i for i, n in enumerate(dict.fromkeys(names))}
            assert (
                ours.channel_id[: len(names)].tolist() == [ids[n] for n in names][: ours.events]
            ), k


def test_a_log_of_more_channels_than_the_compiled_walk_numbers_reads_the_same(tmp_path):
    """300 distinct channels: the compiled walk leaves their numbering to numpy's way."""
    import lcm

    from omnitrack.logs import native

    path = tmp_path / "many.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for i in range(300):
        log.write_event(1000 + i, f"CH{i % 300:04d}", b"\x01" * (i % 40))
        log.write_event(2000 + i, "CH0000", b"x")
    log.close()
    ours = LcmLog(path)
    assert ours.channels == [f"CH{i:04d}" for i in range(300)]
    assert ours.events == 600 and native.MAX_NAMES < 300
    assert [tuple(e) for e in ours] == _reference(path)[0]
