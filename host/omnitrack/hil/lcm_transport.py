"""The LCM transport: every run on a UDP port of its own on the multicast group 239.255.76.67,
ttl=0 and routed to the loopback device, with its own channel prefix (docs/interfaces.md)."""

import os
import socket
import struct
import subprocess
import time

import lcm

from omnitrack.errors import InputError
from omnitrack.hil.transport import Transport, Watch

GROUP = "239.255.76.67"


def port_probe() -> socket.socket:
    """A socket bound to a UDP port no socket holds now. It shares the port (SO_REUSEADDR, as
    every LCM socket does): a run that binds the port while another run's probe holds it is not
    refused with "Address already in use"."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("", 0))
    return s


def free_udp_port() -> int:
    """A UDP port no socket holds now; with the run's own prefix, parallel runs never cross."""
    with port_probe() as s:
        return s.getsockname()[1]


def lcm_url(port: int) -> str:
    # A deep socket buffer absorbs the bursts while a receiver is descheduled.
    return f"udpm://{GROUP}:{port}?ttl=0&recv_buf_size=4194304"


def _socket_inodes(pid: int) -> set:
    inodes = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if link.startswith("socket:["):
                inodes.add(link[8:-1])
    except OSError:
        pass
    return inodes


def _udp_inodes_on(port: int) -> set:
    inodes = set()
    try:
        with open("/proc/net/udp") as f:
            next(f)
            for line in f:
                cols = line.split()
                if int(cols[1].split(":")[1], 16) == port:
                    inodes.add(cols[9])
    except OSError:
        pass
    return inodes


def wait_listening(proc: subprocess.Popen, port: int, timeout_s: float) -> bool:
    """True once `proc` holds a UDP socket bound to `port`. Its LCM instance may still be in its
    self-test then, which drops every other message it receives."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        if _socket_inodes(proc.pid) & _udp_inodes_on(port):
            return True
        time.sleep(0.005)
    return False


LCM_SHORT, LCM_FRAGMENT = b"LC02", b"LC03"  # the magic words of LCM's UDP packets


def channel_of(packet: bytes) -> bytes | None:
    """The channel of an LCM UDP packet (a message, or the first fragment of one), else None."""
    if packet[:4] == LCM_SHORT:
        start = 8  # magic, sequence number
    elif packet[:4] == LCM_FRAGMENT and packet[16:18] == b"\0\0":
        start = 20  # magic, sequence number, size, offset, fragment 0, fragment count
    else:
        return None
    end = packet.find(b"\0", start)
    return packet[start:end] if end >= 0 else None


class _LcmWatch(Watch):
    """A bare UDP socket in the run's group: it receives what the bus carries, but it is no LCM
    instance, so it sends nothing (an LCM instance sends a self-test message when it starts)."""

    def __init__(self, port: int, channel: str):
        self.channel = channel.encode()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((GROUP, port))
            group = struct.pack("4s4s", socket.inet_aton(GROUP), socket.inet_aton("0.0.0.0"))
            self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, group)
        except OSError:
            self.sock.close()
            raise

    def wait(self, proc, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            if proc is not None and proc.poll() is not None:
                return False
            self.sock.settimeout(min(left, 0.05))
            try:
                packet = self.sock.recv(65536)
            except TimeoutError:
                continue
            if channel_of(packet) == self.channel:
                return True
        return False

    def close(self) -> None:
        self.sock.close()


class LcmTransport(Transport):
    carries_plans = True
    name = "lcm"

    def __init__(self, port: int | None = None):
        if port is not None and (
            isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535
        ):
            raise InputError(f"transport lcm: port must be a UDP port number, got {port!r}")
        self.port = port or free_udp_port()
        self.url = lcm_url(self.port)
        self._lc: lcm.LCM | None = None

    def join_args(self, prefix: str) -> list[str]:
        return ["--lcm-url", self.url, "--prefix", prefix]

    def wait_joined(self, proc: subprocess.Popen, timeout_s: float) -> bool:
        return wait_listening(proc, self.port, timeout_s)

    def publish(self, channel: str, data: bytes) -> None:
        if self._lc is None:
            self._lc = lcm.LCM(self.url)
        self._lc.publish(channel, data)

    def watch(self, channel: str) -> Watch:
        return _LcmWatch(self.port, channel)

    def release(self) -> None:
        # An LCM instance also receives: dropped, its socket no longer takes every message.
        self._lc = None
