"""What the bench reads from a running STM32F405 image in QEMU, through QEMU's machine protocol
(QMP) on a Unix socket: the step profile that ot_board_mark keeps (firmware/boards/stm32f405/
ot_stm32_profile.h), the stack's high-water mark (the reset handler paints the stack) and the
fault record. Symbols come from the image's ELF (arm-none-eabi-nm); memory from QMP's pmemsave.
"""

import json
import socket
import struct
import subprocess
import tempfile
from pathlib import Path

from omnitrack.errors import OmnitrackError

PROFILE_MAGIC = 0x464F5250
FAULT_MAGIC = 0x4641554C
STACK_PAINT = 0x5A5A5A5A
STAGES = ("odometry", "trajectory", "law", "output", "step")
FAULT_KINDS = {3: "HardFault", 4: "MemManage", 5: "BusFault", 6: "UsageFault"}
SYMBOLS = ("ot_stm32_profile", "ot_stm32_last_fault", "_sstack", "_estack")
CORE_HZ = 168_000_000
PERIOD_S = 0.001


class MonitorError(OmnitrackError):
    """QEMU's monitor did not answer, or the image's memory does not hold what it should."""


def symbols(elf: Path) -> dict[str, int]:
    try:
        out = subprocess.run(
            ["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True, timeout=30
        ).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        raise MonitorError(f"cannot read the symbols of {elf}: {exc}") from None
    found = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] in SYMBOLS:
            found[parts[2]] = int(parts[0], 16)
    missing = [s for s in SYMBOLS if s not in found]
    if missing:
        raise MonitorError(f"{elf}: no symbol {', '.join(missing)}: not the PIL image?")
    return found


class Qmp:
    def __init__(self, path: Path, timeout_s: float = 5.0):
        try:
            self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self.sock.settimeout(timeout_s)
            self.sock.connect(str(path))
            self.file = self.sock.makefile("rw", encoding="utf-8")
            self._reply()  # the greeting
            self.execute("qmp_capabilities")
        except (OSError, ValueError) as exc:
            raise MonitorError(f"QEMU's monitor at {path}: {exc}") from None

    def _reply(self) -> dict:
        while True:
            line = self.file.readline()
            if not line:
                raise MonitorError("QEMU's monitor closed")
            msg = json.loads(line)
            if "event" not in msg:
                return msg

    def execute(self, command: str, **arguments) -> object:
        req = {"execute": command, **({"arguments": arguments} if arguments else {})}
        try:
            self.file.write(json.dumps(req) + "\n")
            self.file.flush()
            reply = self._reply()
        except (OSError, ValueError) as exc:
            raise MonitorError(f"QEMU's monitor: {command}: {exc}") from None
        if "error" in reply:
            raise MonitorError(f"QEMU's monitor: {command}: {reply['error'].get('desc')}")
        return reply.get("return")

    def memory(self, address: int, size: int) -> bytes:
        with tempfile.TemporaryDirectory(prefix="omnitrack-mem-") as d:
            dump = Path(d) / "mem.bin"
            self.execute("pmemsave", val=address, size=size, filename=str(dump))
            data = dump.read_bytes()
        if len(data) != size:
            raise MonitorError(
                f"QEMU's monitor: {size} bytes asked at 0x{address:08x}, got {len(data)}"
            )
        return data

    def close(self) -> None:
        self.sock.close()


def _fault(raw: bytes) -> dict | None:
    magic, kind, cfsr, hfsr, pc = struct.unpack_from("<5I", raw)
    if magic != FAULT_MAGIC:
        return None
    return {
        "kind": FAULT_KINDS.get(kind, f"exception {kind}"),
        "cfsr": f"0x{cfsr:08x}",
        "hfsr": f"0x{hfsr:08x}",
        "pc": f"0x{pc:08x}",
    }


def read_fault(qmp_path: Path, elf: Path) -> dict | None:
    sym = symbols(elf)
    q = Qmp(qmp_path)
    try:
        return _fault(q.memory(sym["ot_stm32_last_fault"], 20))
    finally:
        q.close()


def profile_figures(raw: bytes) -> dict:
    """The profile's per-stage figures, in guest instructions (-icount shift 0: the guest's
    timers count one per instruction)."""
    magic, stages, bins, width, steps, overhead = struct.unpack_from("<6I", raw)
    if magic != PROFILE_MAGIC or stages != len(STAGES) or not 0 < bins <= 65536 or width == 0:
        raise MonitorError("the image's profile is not there (magic or layout)")
    maxima = struct.unpack_from(f"<{stages}I", raw, 24)
    sums_at = (24 + 4 * stages + 7) // 8 * 8
    sums = struct.unpack_from(f"<{stages}Q", raw, sums_at)
    hist_at = sums_at + 8 * stages
    figures: dict = {"steps": steps, "mark_overhead": overhead, "bin_width": width}
    for k, name in enumerate(STAGES):
        hist = struct.unpack_from(f"<{bins}I", raw, hist_at + 4 * bins * k)
        p99 = None
        if steps:
            need, seen = 0.99 * steps, 0
            for b, n in enumerate(hist):
                seen += n
                if seen >= need:
                    p99 = min((b + 1) * width - 1, maxima[k])  # the bin's top, at most the max
                    break
        figures[name] = {
            "mean": (sums[k] / steps) if steps else None,
            "p99": p99,
            "max": maxima[k],
        }
    step = figures["step"]
    if step["max"] and step["p99"] is not None:
        budget = CORE_HZ * PERIOD_S
        figures["share_of_period"] = {
            "mean": step["mean"] / budget,
            "p99": step["p99"] / budget,
            "max": step["max"] / budget,
            "assumes": "one cycle per instruction at 168 MHz (a lower bound on the chip's cycles)",
        }
    return figures


def profile_size(bins: int = 512, stages: int = len(STAGES)) -> int:
    return (24 + 4 * stages + 7) // 8 * 8 + 8 * stages + 4 * bins * stages


def read_image_state(qmp_path: Path, elf: Path) -> dict:
    sym = symbols(elf)
    q = Qmp(qmp_path)
    try:
        q.execute("stop")  # a still picture of the guest's memory
        head = q.memory(sym["ot_stm32_profile"], 24)
        bins = struct.unpack_from("<6I", head)[2]
        if not 0 < bins <= 65536:
            raise MonitorError("the image's profile is not there (layout)")
        prof = q.memory(sym["ot_stm32_profile"], profile_size(bins))
        lo, hi = sym["_sstack"], sym["_estack"]
        stack = q.memory(lo, hi - lo)
        fault = _fault(q.memory(sym["ot_stm32_last_fault"], 20))
    finally:
        q.close()
    words = struct.unpack(f"<{len(stack) // 4}I", stack)
    untouched = next((k for k, w in enumerate(words) if w != STACK_PAINT), len(words))
    return {
        "machine": "qemu-system-arm -M netduinoplus2, -icount shift=0",
        "instructions": profile_figures(prof),
        "stack_high_water_bytes": (len(words) - untouched) * 4,
        "stack_reserved_bytes": hi - lo,
        "fault": fault,
    }
