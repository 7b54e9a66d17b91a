"""udp:// (XBee Wi-Fi): datagrams go to the robot; only datagrams from it come back."""

import socket
import time

import pytest

from pipeless.link import LinkError, open_transport


def _robot():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(2.0)
    return s


def _read_until(t, n, timeout=2.0):
    got = b""
    end = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < end:
        got += t.read()
        time.sleep(0.001)
    return got


def test_round_trip_and_foreign_datagrams_are_dropped_and_counted():
    robot, stranger = _robot(), _robot()
    rport = robot.getsockname()[1]
    with open_transport(f"udp://127.0.0.1:{rport}?local=0&bind=127.0.0.1") as t:
        assert t.read() == b""                     # non-blocking, nothing yet
        t.write(b"\x01\x00hello\x00")
        data, host_addr = robot.recvfrom(100)
        assert data == b"\x01\x00hello\x00" and host_addr == t.local_address
        stranger.sendto(b"not from the robot", t.local_address)
        robot.sendto(b"from the robot\x00", t.local_address)
        assert _read_until(t, 15) == b"from the robot\x00"
        time.sleep(0.05)
        assert t.read() == b""
        assert t.dropped_datagrams == 1
        assert t.last_foreign_source == f"127.0.0.1:{stranger.getsockname()[1]}"
    robot.close()
    stranger.close()


def test_two_robots_share_one_host_port():
    # XBee Wi-Fi modules all send to the host's DE port by default.
    r1, r2 = _robot(), _robot()
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    shared_port = probe.getsockname()[1]
    probe.close()
    q = f"?local={shared_port}&bind=127.0.0.1"
    t1 = open_transport(f"udp://127.0.0.1:{r1.getsockname()[1]}{q}")
    t2 = open_transport(f"udp://127.0.0.1:{r2.getsockname()[1]}{q}")
    try:
        assert t1.local_address == t2.local_address == ("127.0.0.1", shared_port)
        r1.sendto(b"one", ("127.0.0.1", shared_port))
        r2.sendto(b"two", ("127.0.0.1", shared_port))
        assert _read_until(t2, 3) == b"two"
        assert _read_until(t1, 3) == b"one"
        assert t1.dropped_datagrams == t2.dropped_datagrams == 0
    finally:
        t1.close()
        t2.close()
    # the shared socket is released with its last user: the port can be bound again
    again = open_transport(f"udp://127.0.0.1:{r1.getsockname()[1]}{q}")
    again.close()
    r1.close()
    r2.close()


def test_closed_transport_raises_link_error():
    robot = _robot()
    t = open_transport(f"udp://127.0.0.1:{robot.getsockname()[1]}?local=0&bind=127.0.0.1")
    t.close()
    with pytest.raises(LinkError, match="closed"):
        t.write(b"x")
    robot.close()


def test_port_in_use_is_a_clear_error():
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    port = busy.getsockname()[1]
    with pytest.raises(LinkError) as exc:
        open_transport(f"udp://127.0.0.1:4000?local={port}&bind=127.0.0.1")
    assert f"cannot listen on UDP 127.0.0.1:{port}" in str(exc.value)
    busy.close()
