"""The radio and OI line models: latency, jitter, loss, baud limit, faults, determinism."""

from __future__ import annotations

import pytest

from pipeless.sim.lines import RadioLink, SerialLine
from pipeless.sim.params import RadioParams
from pipeless.sim.rng import substream


def frames(n: int, size: int = 20) -> list[bytes]:
    return [bytes([1 + (i % 200)] * (size - 1)) + b"\x00" for i in range(n)]


def deliver(link: RadioLink, sent: list[tuple[float, bytes]], until: float, dt: float = 0.005):
    out, t, k = [], 0.0, 0
    while t < until:
        while k < len(sent) and sent[k][0] <= t:
            link.send(sent[k][1], t)
            k += 1
        got = link.receive(t)
        if got:
            out.append((round(t, 6), got))
        t += dt
    return out


def test_latency_and_baud_rate():
    link = RadioLink(RadioParams(latency_s=0.010, jitter_s=0.0), substream(0, "r"))
    link.send(b"\x01" * 57 + b"\x00", 0.0)        # 58 bytes = 10.07 ms at 57600
    assert link.receive(0.0200) == b""
    assert len(link.receive(0.0202)) == 58
    # A burst is limited by the byte rate: 10 frames of 58 bytes take >= 100 ms to leave.
    for _ in range(10):
        link.send(b"\x02" * 57 + b"\x00", 1.0)
    assert link.next_arrival() == pytest.approx(1.0 + 58 * 10 / 57600 + 0.010)
    n = 0
    t = 1.0
    while t < 1.2:
        n += len(link.receive(t))
        if t < 1.0 + 10 * 58 * 10 / 57600:
            assert n < 580
        t += 0.001
    assert n == 580


def test_loss_rate_is_per_frame_and_deterministic():
    def run(seed):
        link = RadioLink(RadioParams(loss=0.1, jitter_s=0.004), substream(seed, "r"))
        sent = [(i * 0.01, f) for i, f in enumerate(frames(1000))]
        return link, deliver(link, sent, 10.5)
    a, out_a = run(7)
    b, out_b = run(7)
    c, out_c = run(8)
    assert out_a == out_b
    assert out_a != out_c
    got = b"".join(d for _, d in out_a)
    assert got.count(b"\x00") == 1000 - a.frames_lost
    assert 65 < a.frames_lost < 135
    # Whole frames only: every delivered frame is intact.
    for fr in got.split(b"\x00")[:-1]:
        assert len(fr) == 19 and len(set(fr)) == 1


def test_jitter_keeps_order():
    link = RadioLink(RadioParams(latency_s=0.01, jitter_s=0.05), substream(3, "r"))
    sent = [(i * 0.002, bytes([i % 250 + 1, 0])) for i in range(300)]
    got = b"".join(d for _, d in deliver(link, sent, 2.0))
    assert [x for x in got if x] == [i % 250 + 1 for i in range(300)]


def test_dead_link_and_latency_spike():
    link = RadioLink(RadioParams(latency_s=0.01, jitter_s=0.0), substream(0, "r"))
    link.fault.dead = True
    link.send(b"\x05\x00", 0.0)
    assert link.receive(1.0) == b""
    link.fault.dead = False
    link.fault.spikes.append((1.0, 1.5, 0.2))
    link.send(b"\x05\x00", 1.1)
    assert link.receive(1.25) == b""
    assert link.receive(1.32) == b"\x05\x00"
    link.send(b"\x06\x00", 2.0)                  # after the spike: normal again
    assert link.receive(2.02) == b"\x06\x00"


def test_bytes_without_delimiter_leave_after_the_packet_timeout():
    link = RadioLink(RadioParams(latency_s=0.01, jitter_s=0.0, packet_timeout_s=0.003), substream(0, "r"))
    link.send(b"hello", 0.0)
    assert link.receive(0.05) == b"hello"


def test_serial_line_byte_time():
    line = SerialLine(57600)
    line.send(b"\x8e\x06", 0.0)
    assert line.receive(0.0003) == b""
    assert line.receive(0.00035) == b"\x8e\x06"
