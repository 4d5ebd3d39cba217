"""The bench as a library: transports and targets chosen by name, the run's messages over the
in-process fake transport, and bench.run's result, progress and request."""

import json
import os
import pickle
import shutil
import subprocess
import sys
import threading
import time

import pytest

from hil_support import FIRMWARE, SCENARIOS
from omnitrack.errors import InputError
from omnitrack.hil import bench, processes, target, transport
from omnitrack.hil.board import Board, beside
from omnitrack.hil.fake_transport import FakeTransport
from omnitrack.hil.lcm_transport import LcmTransport
from omnitrack.hil.request import Request, Status
from omnitrack.hil.scenario import load_scenario
from omnitrack.hil.session import RUN_REPEAT_S, Session
from omnitrack.messages import lcmtypes, protocol


def test_transports_are_chosen_by_name():
    assert transport.names() == ["can", "fake", "lcm", "sil"]
    assert transport.names(links_processes=True) == ["can", "lcm", "sil"]
    with transport.create("lcm", port=17667) as link:
        assert isinstance(link, LcmTransport) and link.port == 17667
        assert link.join_args("P_") == ["--lcm-url", link.url, "--prefix", "P_"]
        assert ":17667?" in link.url and "ttl=0" in link.url
    with transport.create("sil", port=17668) as link:
        # the firmware runs inside the plant: only the plant joins the bus, in SIL mode
        assert link.in_process_target
        assert link.plant_args("P_") == ["--lcm-url", link.url, "--prefix", "P_", "--sil"]
    known = r"\(known: can, fake, lcm, sil\)"
    with pytest.raises(InputError, match=r"unknown transport 'ethercat' " + known):
        transport.create("ethercat")
    with pytest.raises(InputError, match="transport lcm: .*colour"):
        transport.create("lcm", colour="red")
    with pytest.raises(InputError, match="port must be a UDP port"):
        transport.create("lcm", port=70000)


def test_a_backend_can_be_registered(monkeypatch):
    monkeypatch.setitem(
        transport.BACKENDS, "loop", ("omnitrack.hil.fake_transport", "FakeTransport")
    )
    assert "loop" in transport.names()
    assert isinstance(transport.create("loop", channel="x"), FakeTransport)


def test_fake_transports_on_one_channel_share_a_bus():
    a, b, c = FakeTransport("bus1"), FakeTransport("bus1"), FakeTransport("bus2")
    try:
        a.publish("X_RUN", b"\x01")
        a.publish("X_PATH", b"\x02")
        assert b.receive() == ("X_RUN", b"\x01") and b.receive() == ("X_PATH", b"\x02")
        assert b.receive() is None
        assert a.receive() is None and c.receive() is None  # not its own, not another bus's
        assert a.published == [("X_RUN", b"\x01"), ("X_PATH", b"\x02")]
    finally:
        for t in (a, b, c):
            t.close()
    with pytest.raises(InputError, match="only objects of this process"):
        a.join_args("X_")


def _request(name, tmp_path, **fields):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    return Request(
        scenario=sc, controller="robust", plant=sc.default_plant, out_dir=tmp_path, **fields
    )


def test_the_run_configuration_goes_out_in_order_on_the_fake_transport(tmp_path):
    """BENCH, then PATH and RUN start; BENCH, PATH and RUN again every RUN_REPEAT_S until step 0
    is answered; RUN stop once the last step is run; the same bytes on every repeat."""
    types = lcmtypes.load()
    req = _request("doorway", tmp_path, seed=11)
    sender, listener = FakeTransport("session"), FakeTransport("session")
    try:
        session = Session(sender, "T_", types, req, steps=500, seed=11)
        session.begin()
        for now, started, stepped in [
            (0.0, False, False),
            (0.1, False, False),
            (RUN_REPEAT_S, False, False),
            (0.3, True, False),
            (0.9, True, False),
            (1.0, True, True),
            (1.1, True, True),
        ]:
            session.tick(now, started, stepped)
        session.end()
        got = []
        while (m := listener.receive()) is not None:
            got.append(m)
    finally:
        sender.close()
        listener.close()
    channels = [ch for ch, _ in got]
    assert channels == ["T_BENCH", "T_PATH", "T_RUN", "T_BENCH", "T_PATH", "T_RUN", "T_RUN"]
    assert got[3] == got[0]
    del got[3]
    info = types.bench_info_t.decode(got[0][1])
    assert (info.scenario, info.seed, info.steps, info.has_door) == ("doorway", 11, 500, 1)
    assert (info.trajectory, info.time_scaling) == (protocol.TRAJ_PATH, 0)
    assert info.path_segments == len(info.path_duration_s) >= 1
    start, stop = (types.run_control_t.decode(got[i][1]) for i in (2, 5))
    assert start.command == protocol.CMD_RUN and start.trajectory == protocol.TRAJ_PATH
    assert start.time_scaling == 0
    assert stop.command == protocol.CMD_STOP and stop.steps == 500
    assert got[1] == got[3] and got[2] == got[4]
    path = types.path_t.decode(got[1][1])
    assert 1 <= path.n_segments <= protocol.PATH_MAX_SEGMENTS
    assert min(path.duration_us[: path.n_segments]) >= protocol.PATH_MIN_DURATION_US


def test_a_bench_run_needs_a_transport_that_links_processes(tmp_path):
    with pytest.raises(InputError, match="transport fake cannot link the plant"):
        bench.run(_request("circle", tmp_path / "out", transport="fake"))
    assert not (tmp_path / "out").exists()


def test_targets_are_chosen_by_name(tmp_path):
    assert target.names() == ["posix", "qemu", "serial", "standin"]
    posix = target.create("posix")
    assert posix.executable == FIRMWARE
    assert posix.board() == beside(FIRMWARE) == Board("posix", posix.board().pwm_period_counts)
    assert json.loads((FIRMWARE.parent / "board.json").read_text())["pwm_period_counts"] == (
        posix.board().pwm_period_counts
    )
    standin = target.create("standin")
    assert standin.executable.name == "standin-fw" and standin.board() == posix.board()
    other = target.create("posix", tmp_path / "fw")
    with pytest.raises(InputError, match="no firmware executable at"):
        other.check()
    with pytest.raises(InputError, match="no board description at"):
        other.board()
    with pytest.raises(
        InputError, match=r"unknown target 'jtag' \(known: posix, qemu, serial, standin\)"
    ):
        target.create("jtag")
    qemu = target.create("qemu", variant="posix-can")
    assert qemu.board().pwm_period_counts == 8400  # the STM32F405's, beside the PIL image
    with pytest.raises(InputError, match="does not speak over this transport"):
        target.create("qemu")  # the LCM build's variant: the image speaks CAN frames only


def test_a_target_can_be_registered(monkeypatch):
    class Elsewhere(target.PosixTarget):
        name = "elsewhere"

    monkeypatch.setitem(target.TARGETS, "elsewhere", Elsewhere)
    assert target.register(Elsewhere) is Elsewhere
    assert isinstance(target.create("elsewhere"), Elsewhere)


def test_a_failed_run_is_a_result_not_an_exception(tmp_path):
    fw = tmp_path / "fw" / "dies"
    fw.parent.mkdir()
    fw.write_text("#!/bin/sh\necho 'error: no bridges here' >&2\nexit 4\n")
    fw.chmod(0o755)
    (fw.parent / "board.json").write_text((FIRMWARE.parent / "board.json").read_text())
    result = bench.run(_request("circle", tmp_path / "out", duration_s=0.5, firmware=fw))
    assert result.status is Status.FAILED and not result.ok
    assert "the firmware exited with status 4 at start: no bridges here" == result.message
    assert result.metrics is None and result.label == "circle robust/changed"


def test_progress_reaches_the_callback_and_seed_and_overrides_leave_the_scenario(tmp_path, target):
    sc = load_scenario(SCENARIOS / "circle.toml")
    before = pickle.dumps(sc)
    seen = []
    req = Request(
        scenario=sc,
        controller="robust",
        plant="changed",
        out_dir=tmp_path / "a",
        duration_s=1.0,
        seed=9,
        plant_overrides={"encoder_noise_counts": 0.8},
        target=target,
        plot=False,
    )
    result = bench.run(req, on_progress=seen.append)
    assert result.ok, result.message
    assert pickle.dumps(sc) == before and sc.seed == 1 and "encoder_noise_counts" not in sc.sensing
    assert result.metrics["seed"] == 9
    steps = [p.step for p in seen]
    assert len(steps) >= 10 and steps == sorted(steps) and steps[-1] == 1000
    assert {(p.label, p.steps) for p in seen} == {("circle robust/changed", 1000)}
    # the override reached the plant: without it (no noise) the same run tracks otherwise
    plain = bench.run(
        Request(
            scenario=sc,
            controller="robust",
            plant="changed",
            out_dir=tmp_path / "b",
            duration_s=1.0,
            seed=9,
            target=target,
            plot=False,
        )
    )
    assert plain.ok and plain.metrics["mean_abs_error"] != result.metrics["mean_abs_error"]
    timing = json.loads((tmp_path / "a" / "timing.json").read_text())
    assert timing["cpu"] == result.cpu


@pytest.mark.parametrize(
    "fields, cause",
    [
        ({"seed": -3}, "seed: must be an integer in 0..2147483647"),
        ({"seed": 2**31}, "seed: must be an integer"),
        ({"plant_overrides": {"wheels": 4}}, "plant override: wheels: unknown plant parameter"),
        (
            {"plant_overrides": {"mass_kg": "heavy"}},
            "plant override: mass_kg: must be a number, got 'heavy'",
        ),
        ({"target": "jtag"}, "unknown target 'jtag'"),
        ({"target": "serial"}, "target serial does not speak over this transport"),
        ({"transport": "ethercat"}, "unknown transport 'ethercat'"),
        ({"controller": "pid"}, "unknown controller 'pid'"),
        ({"plant": "heavy"}, "unknown plant 'heavy'"),
        ({"options": {"time_scaling": 1}}, "options.time_scaling: must be true or false, got 1"),
        ({"options": {"warp": True}}, "options: unknown run option 'warp'"),
    ],
)
def test_bad_requests_are_refused_before_anything_starts(tmp_path, fields, cause):
    req = _request("circle", tmp_path / "out")
    req = Request(**{**req.__dict__, **fields})
    with pytest.raises(InputError, match=cause.replace("(", r"\(").replace(")", r"\)")):
        bench.run(req)
    assert not (tmp_path / "out").exists()


def test_parallel_runs_get_cores_of_their_own():
    pool = processes.CpuPool([0, 1, 2, 3])
    assert pool.acquire() == 3  # one run: the last core, as before
    pool.release(3)
    got, lock = [], threading.Lock()

    def take():
        cpu = pool.acquire()
        with lock:
            got.append(cpu)

    threads = [threading.Thread(target=take) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(got) == [0, 1, 2, 3]
    assert pool.acquire() in (0, 1, 2, 3)  # beyond the cores: shared, the least used first
    for cpu in got:
        pool.release(cpu)
    assert processes.CpuPool([5]).acquire() is None  # one core: nothing to pin


@pytest.mark.parametrize(
    "fields, cause",
    [
        ({"duration_s": 0.0}, "duration_s: must be a finite number of seconds > 0"),
        ({"duration_s": float("nan")}, "duration_s: must be a finite"),
        ({"step_timeout_s": -1}, "step_timeout_s: must be a finite"),
        ({"duration_s": 1e9}, "more than a run counts"),
    ],
)
def test_bad_durations_are_refused(tmp_path, fields, cause):
    with pytest.raises(InputError, match=cause):
        bench.run(_request("circle", tmp_path / "out", **fields))
    assert not (tmp_path / "out").exists()


def test_an_lcm_watch_sees_a_channel_and_sends_nothing():
    """The bench's watch for the plant's first message: a bare socket in the group."""
    import lcm

    with transport.create("lcm") as link, link.watch("W_PLANT") as watch:
        bus = lcm.LCM(link.url)
        heard = []
        bus.subscribe("W_.*", lambda ch, data: heard.append(ch))
        bus.publish("W_SENSORS", b"x")
        assert not watch.wait(None, 0.2)  # another channel
        bus.publish("W_PLANT", b"y" * 3000)  # fragmented: the channel is in the first part
        assert watch.wait(None, 2.0)
        while bus.handle_timeout(50) > 0:
            pass
        assert heard == ["W_SENSORS", "W_PLANT"]  # the watch itself published nothing


def test_a_fake_watch_sees_what_the_bus_carried():
    a, b = FakeTransport("watch"), FakeTransport("watch")
    try:
        w = b.watch("Z_PLANT")
        assert not w.wait(None, 0.0)
        a.publish("Z_PLANT", b"1")
        assert w.wait(None, 0.0)
    finally:
        a.close()
        b.close()


def test_a_log_not_kept_is_scored_in_memory_to_the_same_metrics(tmp_path, monkeypatch):
    """A run that keeps no log writes it to memory (bench.MEMORY_DIR), scores it there and
    removes it: the metrics are those of the same run with its log on disk, key for key (but
    link's section: the logger's wall clock), and no log is left anywhere."""
    memory = tmp_path / "memory"
    memory.mkdir()
    monkeypatch.setattr(bench, "MEMORY_DIR", memory)
    seen = []
    real = bench.compute_metrics

    def scored(path, **kwargs):
        seen.append(path)
        return real(path, **kwargs)

    monkeypatch.setattr(bench, "compute_metrics", scored)
    metrics = {}
    for keep in (True, False):
        req = Request(
            scenario=load_scenario(SCENARIOS / "circle.toml"),
            controller="robust",
            plant="changed",
            out_dir=tmp_path / f"keep-{keep}",
            duration_s=1.0,
            transport="sil",
            plot=False,
            keep_log=keep,
        )
        result = bench.run(req)
        assert result.ok, result.message
        metrics[keep] = json.loads((req.out_dir / "metrics.json").read_text())
        assert (req.out_dir / "run.lcmlog").exists() == keep
    assert seen[0].parent == tmp_path / "keep-True"
    assert seen[1].parent.parent == memory  # scored where it was written
    assert list(memory.iterdir()) == []
    del metrics[True]["link"], metrics[False]["link"]
    assert metrics[True] == metrics[False]


def test_a_log_goes_to_memory_only_where_it_has_room(tmp_path, monkeypatch):
    """Twice the log's size free, or the log is written beside the run (a container's /dev/shm
    may hold only 64 MB; a rose-feasible log is 203 MB)."""
    monkeypatch.setattr(bench, "MEMORY_DIR", tmp_path)
    free = shutil.disk_usage(tmp_path).free
    assert bench._memory_for(1000)
    assert not bench._memory_for(free // bench.LOG_BYTES_PER_STEP)
    monkeypatch.setattr(bench, "MEMORY_DIR", tmp_path / "missing")
    assert not bench._memory_for(1000)


def test_the_memory_of_a_killed_run_is_cleared_by_the_next(tmp_path, monkeypatch):
    """A bench killed mid-run leaves its log in memory; the next run removes the folders of
    processes that are gone, and leaves those of live ones."""
    import subprocess
    import sys

    monkeypatch.setattr(bench, "MEMORY_DIR", tmp_path)
    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    dead = tmp_path / f"{bench.MEMORY_PREFIX}{int(gone.stdout)}-abc"
    live = tmp_path / f"{bench.MEMORY_PREFIX}{os.getpid()}-def"
    other = tmp_path / "someone-else"
    for folder in (dead, live, other):
        folder.mkdir()
        (folder / "run.lcmlog").write_bytes(b"x")
    bench._clear_memory()
    assert not dead.exists() and live.exists() and other.exists()


def test_a_port_probe_never_keeps_a_run_from_its_port():
    """Runs in parallel pick ports by probing; a run that binds its port, as LCM does, while
    another's probe holds that port must not get "Address already in use"."""
    import socket

    from omnitrack.hil import lcm_transport

    with lcm_transport.port_probe() as probe:
        port = probe.getsockname()[1]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as run:
            run.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            run.bind((lcm_transport.GROUP, port))
            assert run.getsockname()[1] == port


def test_process_usage_counts_a_child_s_cpu_time_and_sleeps():
    """usage() reads a live process's CPU time and its sleeps; a process that is gone gives None."""
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import time\nt=time.process_time()\nwhile time.process_time()-t<0.3: pass\n"
            "for _ in range(50): time.sleep(0.001)\ninput()",
        ],
        stdin=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 30
        seen = processes.usage(child.pid)
        while seen is not None and seen["sleeps"] < 50 and time.monotonic() < deadline:
            time.sleep(0.05)
            seen = processes.usage(child.pid)
        assert seen is not None and seen["user_s"] + seen["system_s"] >= 0.2
        assert seen["sleeps"] >= 50
    finally:
        child.kill()
        child.wait()
    assert processes.usage(child.pid) is None
