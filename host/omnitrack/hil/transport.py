"""The bus of a run, between the bench, the plant and the target: one base class and backends
chosen by name, as python-can does it. `lcm` links processes on this machine over LCM; `can`
carries the firmware's frames over a CAN bus (SLCAN on 127.0.0.1, or SocketCAN); `sil` runs the
firmware inside the plant's process; `fake` is an in-process bus for tests.
"""

import abc
import importlib
import subprocess
from typing import Any, ClassVar

from omnitrack.errors import InputError

# name -> (module, class); imported on first use, so that a backend's library loads only when
# a run asks for it
BACKENDS: dict[str, tuple[str, str]] = {
    "lcm": ("omnitrack.hil.lcm_transport", "LcmTransport"),
    "fake": ("omnitrack.hil.fake_transport", "FakeTransport"),
    "can": ("omnitrack.hil.can_transport", "CanTransport"),
    "sil": ("omnitrack.hil.sil_transport", "SilTransport"),
}


class Watch(abc.ABC):
    """Waits for a message on one channel of a bus, sending nothing."""

    @abc.abstractmethod
    def wait(self, proc: subprocess.Popen | None, timeout_s: float) -> bool:
        """True once a message on the channel has passed since the watch began; False if `proc`
        exits or `timeout_s` passes first."""

    def close(self) -> None:  # noqa: B027 (a watch may hold nothing)
        """Stops watching."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _PassingWatch(Watch):
    def wait(self, proc, timeout_s: float) -> bool:
        return True


class Transport(abc.ABC):
    """One run's bus. The bench publishes the run's configuration on it; the plant and the
    target join it through the command-line arguments of join_args."""

    name: ClassVar[str]
    # False for a bus that only objects of this process can use: no plant or target joins it
    links_processes: ClassVar[bool] = True

    @abc.abstractmethod
    def join_args(self, prefix: str) -> list[str]:
        """The arguments that put a plant or firmware process on this bus, on channels named
        `prefix` + NAME."""

    # the firmware build a posix target runs over this bus (build/firmware/<variant>/)
    firmware_variant: ClassVar[str] = "posix"
    # the target starts before the plant: the plant connects to it (an SLCAN device)
    target_first: ClassVar[bool] = False
    # it can carry a FAULT_TRIGGER to the target (trigger_target_fault)
    can_trigger_faults: ClassVar[bool] = False
    # the target runs inside the plant's process (SIL): no target process is started, and the
    # target's run options go to the plant
    in_process_target: ClassVar[bool] = False
    # a timing plan (plan_t) reaches the firmware over it
    carries_plans: ClassVar[bool] = False

    def prepare(self, out_dir) -> None:  # noqa: B027 (most transports write no file of their own)
        """Told the run's output folder before anything starts."""

    def set_session(self, session: int) -> None:  # noqa: B027 (LCM carries it in the messages)
        """Told the run's session identifier before anything starts (CAN: folded into CRCs)."""

    def report(self) -> dict:
        """What the transport saw of the run, for timing.json (nothing by default)."""
        return {}

    def trigger_target_fault(self) -> None:
        """Asks the target to take a fault on purpose (a scenario's target_fault)."""
        raise InputError(f"transport {self.name} cannot ask a target to fault (the can link can)")

    def fault_seen(self) -> dict | None:
        """A fault record the target sent on the bus (CAN's FAULT_RECORD), once one came."""
        return None

    def plant_args(self, prefix: str) -> list[str]:
        return self.join_args(prefix)

    def target_args(self, prefix: str) -> list[str]:
        return self.join_args(prefix)

    def wait_target_joined(self, proc: subprocess.Popen, timeout_s: float) -> bool:
        return self.wait_joined(proc, timeout_s)

    @abc.abstractmethod
    def wait_joined(self, proc: subprocess.Popen, timeout_s: float) -> bool:
        """True once `proc` listens on the bus; False if it exits or `timeout_s` passes first."""

    @abc.abstractmethod
    def publish(self, channel: str, data: bytes) -> None:
        """Sends one message."""

    def watch(self, channel: str) -> Watch:
        """Begins to watch for messages on `channel`; begun before the process that sends them
        starts, it sees the first one. A transport that cannot watch its bus says so with a
        watch that passes at once: join_args and wait_joined are then all the bench has."""
        return _PassingWatch()

    def release(self) -> None:  # noqa: B027 (most transports hold nothing between messages)
        """Lets go of what the transport holds open between messages."""

    def close(self) -> None:
        self.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def register(name: str, module: str, cls: str) -> None:
    """Adds a backend: `cls` in `module`, a subclass of Transport."""
    BACKENDS[name] = (module, cls)


def backend(name: str) -> type[Transport]:
    if name not in BACKENDS:
        raise InputError(f"unknown transport '{name}' (known: {', '.join(sorted(BACKENDS))})")
    module, cls = BACKENDS[name]
    found = getattr(importlib.import_module(module), cls)
    if not (isinstance(found, type) and issubclass(found, Transport)):
        raise InputError(f"transport '{name}': {module}.{cls} is not a Transport")
    return found


def names(links_processes: bool = False) -> list[str]:
    """The registered backends; with links_processes, only those a plant process can join."""
    return sorted(n for n in BACKENDS if not links_processes or backend(n).links_processes)


def create(name: str, **options: Any) -> Transport:
    cls = backend(name)
    try:
        return cls(**options)
    except TypeError as exc:
        raise InputError(f"transport {name}: {exc}") from None
