"""An in-process bus for tests, in the manner of python-can's virtual interface: transports
created with the same channel share one bus, and each receives what the others publish."""

import collections
import subprocess
import threading

from omnitrack.errors import InputError
from omnitrack.hil.transport import Transport, Watch

_buses: dict[str, list["FakeTransport"]] = {}
_buses_lock = threading.Lock()


class _FakeWatch(Watch):
    def __init__(self, transport: "FakeTransport", channel: str):
        self.transport, self.channel = transport, channel
        self.start = len(transport.heard)

    def wait(self, proc, timeout_s: float) -> bool:
        # in-process: what was published is already here
        return any(ch == self.channel for ch, _ in self.transport.heard[self.start :])


class FakeTransport(Transport):
    name = "fake"
    links_processes = False

    def __init__(self, channel: str = "fake", receive_own_messages: bool = False):
        self.channel = channel
        self.receive_own_messages = receive_own_messages
        self.published: list[tuple[str, bytes]] = []  # everything this one sent, in order
        self._inbox: collections.deque[tuple[str, bytes]] = collections.deque()
        self.heard: list[tuple[str, bytes]] = []  # everything on the bus since it joined
        self._closed = False
        with _buses_lock:
            _buses.setdefault(channel, []).append(self)

    def join_args(self, prefix: str) -> list[str]:
        raise InputError("transport fake: only objects of this process can use it")

    def wait_joined(self, proc: subprocess.Popen, timeout_s: float) -> bool:
        return False

    def publish(self, channel: str, data: bytes) -> None:
        if self._closed:
            raise InputError("transport fake: publish after close")
        self.published.append((channel, bytes(data)))
        with _buses_lock:
            peers = list(_buses.get(self.channel, []))
        for peer in peers:
            peer.heard.append((channel, bytes(data)))
            if peer is not self or self.receive_own_messages:
                peer._inbox.append((channel, bytes(data)))

    def watch(self, channel: str) -> Watch:
        return _FakeWatch(self, channel)

    def receive(self) -> tuple[str, bytes] | None:
        """The oldest message not yet received, or None."""
        return self._inbox.popleft() if self._inbox else None

    def close(self) -> None:
        self._closed = True
        with _buses_lock:
            peers = _buses.get(self.channel, [])
            if self in peers:
                peers.remove(self)
            if not peers:
                _buses.pop(self.channel, None)
