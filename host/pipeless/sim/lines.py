"""Byte pipes with time: the wired OI UART and the XBee radio (one direction each).

Both are FIFO and limit the byte rate to the baud rate (10 bit times per byte, 8N1).
The radio additionally packetises (a frame = bytes up to a 0x00 delimiter, or bytes left
idle for `packet_timeout_s`), delays each packet by latency + jitter (+ any active
latency spike) and drops whole packets with the loss probability or while the link is
killed. All randomness comes from the RNG handed in, so a seed fixes every byte's fate.
"""

from __future__ import annotations

import random
from collections import deque

from .params import RadioOverrides, RadioParams

MAX_PACKET = 100  # XBee RF payload; longer runs without a delimiter are split


class SerialLine:
    """A wired UART: bytes arrive one byte time apart, in order, none lost."""

    def __init__(self, baud: int) -> None:
        self.byte_s = 10.0 / baud
        self._free_at = 0.0
        self._q: deque[tuple[float, bytes]] = deque()   # (time the last byte arrives, chunk)

    def send(self, data: bytes, t: float) -> None:
        if not data:
            return
        start = max(t, self._free_at)
        self._free_at = start + len(data) * self.byte_s
        # Split long chunks so that a reader sees a query reply build up byte-wise-ish.
        step = 16
        for i in range(0, len(data), step):
            part = data[i:i + step]
            self._q.append((start + (i + len(part)) * self.byte_s, part))

    def receive(self, t: float) -> bytes:
        if not self._q or self._q[0][0] > t:
            return b""
        out = bytearray()
        q = self._q
        while q and q[0][0] <= t:
            out += q.popleft()[1]
        return bytes(out)

    def pending(self) -> bool:
        return bool(self._q)

    def next_arrival(self) -> float | None:
        return self._q[0][0] if self._q else None


class RadioLink:
    """One direction of one XBee link."""

    def __init__(self, params: RadioParams, rng: random.Random) -> None:
        self.params = params
        self.fault = RadioOverrides()
        self.rng = rng
        self.byte_s = 10.0 / params.baud
        self._partial = bytearray()
        self._partial_t = 0.0
        self._free_at = 0.0
        self._last_arrival = 0.0
        self._q: deque[tuple[float, bytes]] = deque()
        self.frames_sent = 0
        self.frames_lost = 0
        self.bytes_sent = 0

    # -- settings ----------------------------------------------------------------------
    def latency(self, t: float) -> float:
        base = self.fault.latency_s if self.fault.latency_s is not None else self.params.latency_s
        extra = sum(e for t0, t1, e in self.fault.spikes if t0 <= t < t1)
        return base + extra

    def jitter(self) -> float:
        return self.fault.jitter_s if self.fault.jitter_s is not None else self.params.jitter_s

    def loss(self) -> float:
        return self.fault.loss if self.fault.loss is not None else self.params.loss

    # -- bytes -------------------------------------------------------------------------
    def send(self, data: bytes, t: float) -> None:
        if not data:
            return
        self.flush_idle(t)
        self.bytes_sent += len(data)
        start = 0
        while True:
            i = data.find(b"\x00", start)
            if i < 0:
                break
            self._partial += data[start:i + 1]
            self._packet(bytes(self._partial), t)
            self._partial.clear()
            start = i + 1
        if start < len(data):
            self._partial += data[start:]
            self._partial_t = t
            while len(self._partial) >= MAX_PACKET:
                self._packet(bytes(self._partial[:MAX_PACKET]), t)
                del self._partial[:MAX_PACKET]

    def flush_idle(self, t: float) -> None:
        """Bytes without a delimiter leave as a packet after the packetisation timeout."""
        if self._partial and t - self._partial_t >= self.params.packet_timeout_s:
            self._packet(bytes(self._partial), self._partial_t + self.params.packet_timeout_s)
            self._partial.clear()

    def _packet(self, pkt: bytes, t: float) -> None:
        self.frames_sent += 1
        start = max(t, self._free_at)
        done = start + len(pkt) * self.byte_s
        self._free_at = done   # the sending UART is busy whether or not the packet survives
        # Draw both random numbers every time so a fault setting does not shift the stream.
        u_loss = self.rng.random()
        u_jit = self.rng.random()
        if self.fault.dead or u_loss < self.loss():
            self.frames_lost += 1
            return
        arrival = max(done + self.latency(start) + u_jit * self.jitter(), self._last_arrival)
        self._last_arrival = arrival
        self._q.append((arrival, pkt))

    def receive(self, t: float) -> bytes:
        self.flush_idle(t)
        q = self._q
        if not q or q[0][0] > t:
            return b""
        out = bytearray()
        while q and q[0][0] <= t:
            out += q.popleft()[1]
        return bytes(out)

    def idle(self) -> bool:
        return not self._q and not self._partial

    def next_arrival(self) -> float | None:
        if self._q:
            return self._q[0][0]
        if self._partial:
            return self._partial_t + self.params.packet_timeout_s
        return None
