"""serial:// over a real pseudo-terminal and over pyserial's socket:// URL, byte-exact."""

import socket
import threading
import time

import pytest

from pipeless.link import LinkError, open_transport
from pipeless.link.pty_bridge import PtyBridge

# Every byte value, including the ones a cooked tty would eat or translate
# (0x00 delimiter, \n, \r, XON/XOFF, ^C, ^D, DEL).
ALL_BYTES = bytes(range(256)) * 2


def _read_n(t, n, timeout=2.0):
    got = b""
    end = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < end:
        got += t.read()
        time.sleep(0.001)
    return got


class _EchoTransport:
    """Far end of the bridge: hands back what it received (stands in for a robot)."""
    uri = "echo"

    def __init__(self):
        self.buf = b""

    def write(self, data):
        self.buf += data

    def read(self):
        out, self.buf = self.buf, b""
        return out

    def close(self):
        pass


def test_pty_bridge_is_raw_and_byte_exact_both_ways():
    echo = _EchoTransport()
    with PtyBridge() as bridge:
        t = open_transport(f"serial://{bridge.path}?baud=57600")
        try:
            assert t.read() == b""
            t.write(ALL_BYTES)
            end = time.monotonic() + 2
            while bridge.bytes_to_agv < len(ALL_BYTES) and time.monotonic() < end:
                bridge.pump(echo)
                time.sleep(0.001)
            for _ in range(20):
                bridge.pump(echo)
            assert _read_n(t, len(ALL_BYTES)) == ALL_BYTES
        finally:
            t.close()
        with pytest.raises(LinkError, match="closed"):
            t.read()


def test_socket_url_bridge():
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]

    def serve():
        conn, _ = server.accept()
        data = b""
        while len(data) < len(ALL_BYTES):
            data += conn.recv(4096)
        conn.sendall(data[::-1])
        time.sleep(0.3)
        conn.close()

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    with open_transport(f"serial://socket://127.0.0.1:{port}") as t:
        t.write(ALL_BYTES)
        assert _read_n(t, len(ALL_BYTES)) == ALL_BYTES[::-1]
        th.join(2)
        with pytest.raises(LinkError, match="read failed"):
            end = time.monotonic() + 2
            while time.monotonic() < end:
                t.read()
                time.sleep(0.01)
    server.close()


def test_serial_port_is_exclusive():
    with PtyBridge() as bridge:
        with open_transport(f"serial://{bridge.path}"):
            with pytest.raises(LinkError) as exc:
                open_transport(f"serial://{bridge.path}")
            assert bridge.path in str(exc.value)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")   # pyserial's own thread setup
def test_rfc2217_url_bridge_escapes_telnet_bytes():
    # A minimal RFC 2217 server (pyserial's PortManager) on a loopback serial port: what we
    # send comes back, including 0xFF, which telnet must escape on the wire.
    import serial
    from serial.rfc2217 import PortManager

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    stop = threading.Event()

    class _Conn:
        def __init__(self, sock):
            self.sock = sock

        def write(self, data):
            self.sock.sendall(data)

    def serve():
        conn, _ = server.accept()
        conn.settimeout(0.01)
        loop = serial.serial_for_url("loop://", timeout=0)
        manager = PortManager(loop, _Conn(conn))
        while not stop.is_set():
            try:
                data = conn.recv(4096)
                if not data:
                    break
                loop.write(b"".join(manager.filter(data)))
            except socket.timeout:
                pass
            back = loop.read(4096)
            if back:
                conn.sendall(b"".join(manager.escape(back)))
        conn.close()

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        with open_transport(f"serial://rfc2217://127.0.0.1:{port}?baud=57600") as t:
            t.write(ALL_BYTES)
            assert _read_n(t, len(ALL_BYTES), timeout=5) == ALL_BYTES
    finally:
        stop.set()
        th.join(2)
        server.close()
