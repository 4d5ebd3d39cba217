"""`omnitrack log info` on a log that lcm-logger (from the lcm package) recorded beside the
bench."""

import json
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import lcm

from log_support import ROOT, omnitrack
from omnitrack.hil import lcm_transport

LCM_LOGGER = Path(lcm.LCM_BIN_DIR).resolve() / "lcm-logger"


def test_info_on_lcm_logger_log_lists_the_bench_channels(tmp_path):
    port = lcm_transport.free_udp_port()
    ours = tmp_path / "lcm-logger.lcmlog"
    logger = subprocess.Popen(
        [str(LCM_LOGGER), "-q", "-f", f"--lcm-url={lcm_transport.lcm_url(port)}", str(ours)]
    )
    try:
        assert lcm_transport.wait_listening(logger, port, 10.0), "lcm-logger did not subscribe"
        # --realtime paces the run to the wall clock, so a second subscriber keeps up
        proc = omnitrack(
            "hil",
            "run",
            ROOT / "hil" / "scenarios" / "circle.toml",
            "--duration",
            "1.5",
            "--realtime",
            "--lcm-port",
            port,
            "--out",
            tmp_path / "run",
            "--quiet",
        )
        assert proc.returncode == 0, proc.stderr
        time.sleep(0.5)  # the last messages and the logger's flush interval
    finally:
        logger.send_signal(signal.SIGINT)
        logger.wait(timeout=10)
    infos = []
    for log in (tmp_path / "run" / "run.lcmlog", ours):
        proc = omnitrack("log", "info", "--json", log)
        assert proc.returncode == 0, proc.stderr
        infos.append({c["channel"]: c for c in json.loads(proc.stdout)["channels"]})
    bench, logger_view = infos
    # LCM's UDP transport sends one LCM_SELF_TEST message when a subscriber starts; the bench
    # does not record it. It must show as an unknown type, and be the only extra channel.
    assert logger_view.pop("LCM_SELF_TEST")["type"] == "unknown"
    assert set(bench) == set(logger_view)
    counted = Counter(e.channel for e in lcm.EventLog(str(ours), "r"))
    for channel, c in logger_view.items():
        assert c["type"] == bench[channel]["type"]
        assert c["count"] == counted[channel]
        if c["missing_seq"] is None:
            # no sequence numbers to account for a drop: the run's first message of the
            # channel precedes any stepping traffic, so it is always there
            assert 1 <= c["count"] <= bench[channel]["count"]
        else:
            # lcm-logger keeps a short subscription queue and can drop a burst when it is
            # descheduled; info must account for every dropped step as a sequence gap.
            b = bench[channel]
            assert b["missing_seq"] == 0
            outside = (c["first_seq"] - b["first_seq"]) + (b["last_seq"] - c["last_seq"])
            assert (
                c["count"] - c["duplicates"] + c["missing_seq"] + outside
                == b["count"] - b["duplicates"]
            )
    assert {c["type"] for c in bench.values()} >= {
        "sensors_t",
        "actuators_t",
        "telemetry_t",
        "plant_state_t",
        "run_control_t",
        "bench_info_t",
    }
