"""The STM32F405 image as a target: `qemu` boots the processor-in-the-loop image in QEMU's
netduinoplus2 under -icount, `serial` drives it on a real board over USB-serial (SLCAN) or a
CAN adapter (SocketCAN). Both speak the CAN frames of hil/msg/omnitrack.dbc, so they run over
the can transport only.

A serial SLCAN device has room for one peer, and a run has two on its bus (the plant and the
bench); omnitrack-slcan-hub (hil/hub/) holds the device and serves both on 127.0.0.1, in the
place of the SLCAN server a posix CAN build runs itself. For QEMU, the hub also starts QEMU and
ends it; after the run the bench reads the image's step profile, its painted stack and its fault
record from the guest's memory through QEMU's machine protocol (hil/qemu_monitor.py).
"""

import shutil
import struct
import sys
import tempfile
from pathlib import Path
from typing import ClassVar

from omnitrack import builddir
from omnitrack.errors import InputError
from omnitrack.hil import qemu_monitor
from omnitrack.hil.board import Board, beside, qemu_board
from omnitrack.hil.can_transport import free_tcp_port
from omnitrack.hil.target import Target

QEMU = "qemu-system-arm"
ICOUNT_SHIFT = 0  # one instruction is 2**0 ns of the guest's clock: its timers count instructions
# What the image was built with (firmware/links/stm32-can/main.c): the bench must match it.
IMAGE_NODE = 1
IMAGE_TELEMETRY_EVERY = 10


def pil_image(root: Path | None = None) -> Path:
    """The processor-in-the-loop image in the build directory, or in the build tree `root`: the
    image that the [qemu] table of its board.toml names."""
    return (root or builddir.build_dir()) / "firmware" / qemu_board().image


def hub_executable() -> Path:
    return builddir.path("hil", "omnitrack-slcan-hub")


def _options(join_args: list[str]) -> dict[str, str]:
    """The CAN transport's target arguments (--slcan-listen PORT, --node N, ...) as a dict."""
    found = {}
    it = iter(join_args)
    for arg in it:
        if arg.startswith("--"):
            found[arg[2:]] = next(it, "")
    return found


class _ImageTarget(Target):
    """The STM32F405 PIL image; `executable` is its ELF, with board.json beside it."""

    variants = ("posix-can",)  # the CAN transport's build: these targets speak its frames
    default_transport: ClassVar[str | None] = "can"
    replay_plant = "omnitrack-plant-stm32f405-pwm"  # the bridges count in the image's PWM period

    @classmethod
    def default_executable(cls, variant: str = "posix") -> Path:
        return pil_image()

    def board(self) -> Board:
        return beside(self.executable)

    def check(self) -> None:
        hint = None if self.given else builddir.MAKE_HINT
        if not self.executable.is_file():
            raise InputError(
                f"no STM32F405 image at {self.executable}" + (f" ({hint})" if hint else "")
            )
        builddir.require_executable(hub_executable(), "SLCAN hub", builddir.MAKE_HINT)

    def _check_image_link(self, link) -> None:
        if getattr(link, "node", IMAGE_NODE) != IMAGE_NODE:
            raise InputError(f"target {self.name}: the image is CAN node {IMAGE_NODE}")
        if getattr(link, "telemetry_every", IMAGE_TELEMETRY_EVERY) != IMAGE_TELEMETRY_EVERY:
            raise InputError(
                f"target {self.name}: the image sends its slow telemetry every "
                f"{IMAGE_TELEMETRY_EVERY} steps"
            )


class QemuTarget(_ImageTarget):
    """The PIL image in qemu-system-arm -M netduinoplus2 -icount: its USART2 is a TCP socket
    on 127.0.0.1 that the hub connects to; the machine protocol is a Unix socket in a private
    folder of this run."""

    name = "qemu"
    share_core = False  # QEMU's own threads hand each byte over: pinned with the plant, they wait

    def __init__(self, executable: Path | None = None, variant: str = "posix"):
        super().__init__(executable, variant)
        self._dir: tempfile.TemporaryDirectory | None = None
        self.qmp_path: Path | None = None

    @classmethod
    def built_executable(cls, root: Path, variant: str = "posix") -> Path | None:
        # a board runs the image flashed on it; QEMU boots the one the build makes
        return pil_image(root)

    def check(self) -> None:
        super().check()
        if shutil.which(QEMU) is None:
            raise InputError(f"{QEMU} is not installed (make deps installs it)")

    def check_link(self, link) -> None:
        self._check_image_link(link)
        if getattr(link, "interface", None) != "slcan" or getattr(link, "device", None):
            raise InputError("target qemu: the image's USART carries SLCAN (--can-interface slcan)")

    def command(self, join_args: list[str]) -> list[str]:
        opts = _options(join_args)
        listen = opts.get("slcan-listen")
        if not listen:
            raise InputError("target qemu runs over --link can with --can-interface slcan")
        if self._dir is not None:
            self._dir.cleanup()
        self._dir = tempfile.TemporaryDirectory(prefix="omnitrack-qemu-")
        self.qmp_path = Path(self._dir.name) / "qmp.sock"
        serial_port = free_tcp_port()
        qemu = [
            QEMU,
            "-M",
            qemu_board().machine,
            "-display",
            "none",
            "-icount",
            f"shift={ICOUNT_SHIFT},sleep=off",
            "-kernel",
            str(self.executable),
            "-serial",
            "null",  # USART1
            "-serial",
            f"tcp:127.0.0.1:{serial_port},server=on,wait=off,nodelay=on",  # USART2: the link
            "-monitor",
            "none",
            "-qmp",
            f"unix:{self.qmp_path},server=on,wait=off",
        ]
        return [
            str(hub_executable()),
            "--device",
            f"tcp:{serial_port}",
            "--slcan-listen",
            listen,
            "--",
            *qemu,
        ]

    def collect(self) -> dict:
        """The image's profile, stack and fault record, read from the guest's memory."""
        if self.qmp_path is None:
            return {}
        try:
            return {"pil": qemu_monitor.read_image_state(self.qmp_path, self.executable)}
        except (qemu_monitor.MonitorError, struct.error) as exc:
            return {"pil": {"error": str(exc)}}

    def fault(self) -> dict | None:
        """The fault record the image keeps, once it has taken a fault (None before)."""
        if self.qmp_path is None:
            return None
        try:
            return qemu_monitor.read_fault(self.qmp_path, self.executable)
        except qemu_monitor.MonitorError:
            return None

    def release(self) -> None:
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None


class SerialTarget(_ImageTarget):
    """The PIL image on a board: over USB-serial (--can-interface slcan --can-channel
    /dev/ttyUSB0[@BAUD]) the hub holds the port; on a CAN bus (--can-interface socketcan
    --can-channel can0) the plant and the bench open the bus themselves and the board needs no
    process here, so a placeholder stands for it until the run ends."""

    name = "serial"

    def check_link(self, link) -> None:
        self._check_image_link(link)
        interface = getattr(link, "interface", None)
        device = getattr(link, "device", None)
        if interface == "slcan" and not device:
            raise InputError(
                "target serial: --can-channel names the board's serial port, e.g. /dev/ttyUSB0"
            )
        if device and not Path(device.split("@", 1)[0]).exists():
            raise InputError(f"target serial: no serial port at {device.split('@', 1)[0]}")

    def command(self, join_args: list[str]) -> list[str]:
        opts = _options(join_args)
        if "slcan-device" in opts:
            return [
                str(hub_executable()),
                "--device",
                f"serial:{opts['slcan-device']}",
                "--slcan-listen",
                opts["slcan-listen"],
            ]
        # SocketCAN: the board is on the bus; this process only stands for it in the run.
        return [sys.executable, "-c", "import signal; signal.pause()"]
