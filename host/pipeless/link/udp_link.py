"""udp:// transport for XBee Wi-Fi modules.

An XBee in transparent mode sends its serial bytes as UDP datagrams to the host on its
destination port (DE) and accepts datagrams on its service port (C0); both default to
0x2616. Several robots therefore commonly send to the SAME host port, so transports that
listen on the same local port share one socket, and each keeps only the datagrams whose
source is its own robot. Anything from another address is dropped and counted, never
mistaken for robot data.
"""

from __future__ import annotations

import socket
from collections import defaultdict

from ..model.host_address import ipv4_address
from .base import LinkError, Transport
from .uri import LinkUri

_MAX_DATAGRAM = 2048
_MAX_DRAIN = 64


class _SharedSocket:
    """One bound UDP socket, demultiplexed by source address among the transports on it."""

    _open: dict[tuple[str, int], "_SharedSocket"] = {}

    def __init__(self, bind: str, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sock.bind((bind, port))
        self.key = (bind, port)
        self.inboxes: dict[tuple[str, int], bytearray] = defaultdict(bytearray)
        self.members: dict[tuple[str, int], "UdpTransport"] = {}

    @classmethod
    def acquire(cls, bind: str, port: int) -> "_SharedSocket":
        if port and (bind, port) in cls._open:
            return cls._open[(bind, port)]
        shared = cls(bind, port)
        if port:
            cls._open[(bind, port)] = shared
        return shared

    def release(self, remote: tuple[str, int]) -> None:
        self.members.pop(remote, None)
        self.inboxes.pop(remote, None)
        if not self.members:
            self._open.pop(self.key, None)
            self.sock.close()

    def _is_own(self, source: tuple[str, int]) -> bool:
        bind, port = self.sock.getsockname()[:2]
        return source[1] == port and (source[0] == bind or source[0].startswith("127."))

    def drain(self) -> None:
        # Bounded: a flood of datagrams costs one call at most _MAX_DRAIN of them; the rest
        # wait in the kernel for the next tick (or are dropped there).
        for _ in range(_MAX_DRAIN):
            try:
                data, source = self.sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:
                # ICMP port unreachable from an earlier send: not data, but a sign that
                # nothing listens where one of the members sends.
                for member in self.members.values():
                    member.refused += 1
                continue
            source = (source[0], source[1])
            if self._is_own(source):
                # A robot "on this host at this socket's own port" is this socket: what
                # arrives are the frames it just sent, never a robot's answer.
                for member in self.members.values():
                    member.own_datagrams += 1
                continue
            if source in self.members:
                self.inboxes[source] += data
            else:
                for member in self.members.values():
                    member.dropped_datagrams += 1
                    member.last_foreign_source = f"{source[0]}:{source[1]}"


class UdpTransport(Transport):
    """Datagrams to HOST:PORT; only datagrams from exactly that address are accepted."""

    def __init__(self, link: LinkUri) -> None:
        self.uri = link.uri
        self.dropped_datagrams = 0          # from any other address
        self.last_foreign_source: str | None = None
        self.own_datagrams = 0              # our own frames, heard back on a loopback address
        self.refused = 0                    # ICMP port unreachable reports
        try:
            self.remote = ipv4_address(link.target, link.port, socket.SOCK_DGRAM)
        except (socket.gaierror, UnicodeError) as exc:
            raise LinkError(f"{link.uri}: cannot resolve host {link.target!r}: "
                            f"{getattr(exc, 'strerror', None) or exc}") from None
        local_port = int(link.params.get("local", link.port))
        bind = link.params.get("bind", "0.0.0.0")
        try:
            self._shared = _SharedSocket.acquire(bind, local_port)
        except OSError as exc:
            raise LinkError(f"{link.uri}: cannot listen on UDP {bind}:{local_port}: "
                            f"{exc.strerror}") from None
        if self.remote in self._shared.members:
            shared, self._shared = self._shared, None
            if not shared.members:
                shared.release(self.remote)
            raise LinkError(f"{link.uri}: another transport already talks to {ip}:{port}")
        self._shared.members[self.remote] = self

    @property
    def local_address(self) -> tuple[str, int]:
        """The (ip, port) this transport listens on; the robot must send here."""
        self._require_open()
        return self._shared.sock.getsockname()[:2]

    def write(self, data: bytes) -> None:
        shared = self._require_open()
        try:
            shared.sock.sendto(data, self.remote)
        except OSError as exc:
            raise LinkError(f"{self.uri}: send failed: {exc.strerror or exc}") from None

    def read(self) -> bytes:
        shared = self._require_open()
        shared.drain()
        box = shared.inboxes.get(self.remote)
        if not box:
            return b""
        data = bytes(box)
        box.clear()
        return data

    def close(self) -> None:
        if self._shared is not None:
            self._shared.release(self.remote)
            self._shared = None

    def _require_open(self) -> _SharedSocket:
        if self._shared is None:
            raise LinkError(f"{self.uri}: transport is closed")
        return self._shared
