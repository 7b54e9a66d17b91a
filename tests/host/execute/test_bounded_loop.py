"""No device can stall the control loop: against each misbehaving PLC and camera (conftest.py),
every call the loop makes into the device returns within 20 ms of the loop's own time
(wall time minus run-queue wait, measured per call by DeviceMeter: honest on a loaded
machine), and the device fails with a clear message instead of hanging. The overrun guard
stops every AGV and names the device when a tick takes too long.

The misbehaving servers (`BadServer`, on 127.0.0.1, each alive at most LIFETIME_S):

PLC (TCP, one exchange per connection): ``streaming`` (endless bytes, never a terminator),
``silent`` (reads the request, never answers), ``half`` (half a reply, then nothing),
``closing`` (closes at once), ``slowloris`` (one byte every 50 ms, never a terminator),
``syn-drop`` (a listening socket whose accept queue is full and that never accepts: SYNs
are dropped, connects never complete).

Camera (HTTP): ``huge-jpeg`` (a valid MJPEG stream whose JPEGs declare 12000×12000),
``wrong-size`` (valid 320×240 JPEGs against another calibration), ``no-boundary`` (an
MJPEG head, then megabytes without a boundary), ``slowloris`` (the response head one byte
every 50 ms), ``silent`` (accepts, never answers), ``syn-drop``.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from unittest import mock

import cv2
import numpy as np
import pytest

from pipeless.execute.loop_guard import DeviceMeter, Metered, OverrunGuard
from pipeless.stations.base import DeviceOp, OpStatus
from pipeless.stations.framing import Framing
from pipeless.stations.plc_tcp import PlcTcpDriver, resolve_plc
from pipeless.stations.base import StationError
from pipeless.vision.mjpeg import MjpegStreamSource, jpeg_size


CALL_LIMIT_S = 0.020

LIFETIME_S = 180.0   # the server process also ends when the test closes its stdin


def small_jpeg(width: int = 320, height: int = 240) -> bytes:
    return cv2.imencode(".jpg", np.full((height, width, 3), 90, np.uint8))[1].tobytes()


def declared_size(jpeg: bytes, width: int, height: int) -> bytes:
    """The JPEG with its frame header claiming width×height (decoding it would allocate that)."""
    data = bytearray(jpeg)
    i = data.find(b"\xff\xc0")
    data[i + 5:i + 7] = height.to_bytes(2, "big")
    data[i + 7:i + 9] = width.to_bytes(2, "big")
    return bytes(data)


class BadServer:
    """A TCP server on 127.0.0.1 with one misbehaviour (module docstring)."""

    def __init__(self, kind: str, behaviour: str) -> None:
        self.kind, self.behaviour = kind, behaviour
        self._stop = threading.Event()
        self._conns: list[socket.socket] = []
        self._fillers: list[socket.socket] = []
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self._deadline = time.monotonic() + LIFETIME_S
        if behaviour == "syn-drop":
            self.sock.listen(0)
            # Fill the accept queue (never accepted): the kernel drops further SYNs.
            for _ in range(4):
                c = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                c.setblocking(False)
                c.connect_ex(("127.0.0.1", self.port))
                self._fillers.append(c)
            time.sleep(0.05)
            return
        self.sock.listen(16)
        self.sock.settimeout(0.05)
        threading.Thread(target=self._accept, daemon=True, name=f"bad {kind} {behaviour}").start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/stream.mjpg"

    def _alive(self) -> bool:
        return not self._stop.is_set() and time.monotonic() < self._deadline

    def _accept(self) -> None:
        while self._alive():
            try:
                conn, _ = self.sock.accept()
            except (socket.timeout, OSError):
                continue
            self._conns.append(conn)
            threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    def _send(self, conn: socket.socket, data: bytes) -> bool:
        try:
            conn.sendall(data)
            return True
        except OSError:
            return False

    def _serve(self, conn: socket.socket) -> None:
        conn.settimeout(0.2)
        b = self.behaviour
        if b == "closing":
            conn.close()
            return
        if self.kind == "plc":
            try:
                conn.recv(64)
            except OSError:
                pass
            if b == "half":
                self._send(conn, b"OK")
            while self._alive():
                if b == "streaming" and not self._send(conn, b"x" * 65536):
                    return
                if b == "slowloris":
                    if not self._send(conn, b"O"):
                        return
                    time.sleep(0.05)
                if b in ("silent", "half"):
                    time.sleep(0.05)
            return
        # camera
        try:
            conn.recv(4096)
        except OSError:
            pass
        head = (b"HTTP/1.0 200 OK\r\nContent-Type: multipart/x-mixed-replace; boundary=f\r\n\r\n")
        if b == "slowloris":
            for byte in head[:-4]:
                if not self._alive() or not self._send(conn, bytes([byte])):
                    return
                time.sleep(0.05)
            return
        if b == "silent":
            while self._alive():
                time.sleep(0.05)
            return
        if not self._send(conn, head):
            return
        jpeg = {"huge-jpeg": declared_size(small_jpeg(), 12000, 12000),
                "wrong-size": small_jpeg(320, 240)}.get(b)
        while self._alive():
            if jpeg is not None:
                part = (b"--f\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % len(jpeg)
                        + jpeg + b"\r\n")
                ok = self._send(conn, part)
                time.sleep(0.05)
            else:  # no-boundary
                ok = self._send(conn, b"\xff" * 262144)
            if not ok:
                return

    def close(self) -> None:
        self._stop.set()
        for s in (*self._conns, *self._fillers, self.sock):
            try:
                s.close()
            except OSError:
                pass




def _poll_plc(port: int, framing: dict, seconds: float = 1.5):
    meter = DeviceMeter()
    drv = Metered(PlcTcpDriver(port=port, framing=Framing(framing), io_timeout_s=0.3, retries=1),
                  meter, "PLC")
    handle = drv.start(DeviceOp(3, "open", 500, duration_s=0.1, timeout_s=5.0), 0.0)
    t0, res = time.monotonic(), None
    while time.monotonic() - t0 < seconds:
        res = drv.poll(handle, time.monotonic() - t0)
        if res.status is not OpStatus.RUNNING:
            break
        time.sleep(0.002)
    drv.close()
    return meter.devices["PLC"], res


@pytest.mark.parametrize("framing", [{"kind": "text"}, {"kind": "binary"}], ids=["text", "binary"])
@pytest.mark.parametrize("behaviour, why", [
    ("streaming", "no complete reply"),
    ("silent", "no reply within the I/O timeout"),
    ("half", ""),                       # text: no terminator → timeout; binary: "OK" is a reply
    ("closing", "PLC at 127.0.0.1"),   # "connection closed …" or "… reset by peer"
    ("slowloris", ""),
    ("syn-drop", "no reply within the I/O timeout"),
])
def test_bad_plc_never_stalls_a_poll(bad, behaviour, why, framing):
    fig, res = _poll_plc(bad.ports[("plc", behaviour)], framing)
    assert fig.worst_own_s <= CALL_LIMIT_S, (behaviour, fig)
    assert res is not None
    if why and not (framing["kind"] == "binary" and behaviour == "streaming"):
        assert res.status is OpStatus.FAILED and why in res.error, (behaviour, res)


def test_streaming_plc_is_cut_off_at_the_byte_cap(bad):
    fig, res = _poll_plc(bad.ports[("plc", "streaming")], {"kind": "text"})
    assert res.status is OpStatus.FAILED and "the framing allows 256" in res.error, res
    assert fig.calls < 200   # it failed at once, not after the I/O timeout of polling


def test_text_framing_scans_only_new_bytes():
    f = Framing({"kind": "text"})
    buf = bytearray()
    scanned = 0
    for _ in range(2000):
        assert f.reply_end(buf, scanned) is None
        scanned = len(buf)
        buf += b"x" * 100
    buf += b"OK 0\n"
    assert f.reply_end(buf, scanned) == len(buf)
    assert f.reply_end(b"OK 0\n", 0) == 5 and f.reply_end(b"OK 0", 0) is None


def test_plc_host_name_is_resolved_before_the_run():
    drv = PlcTcpDriver(host="localhost", port=8000)
    assert drv.address == ("127.0.0.1", 8000)
    # the loopback names never depend on the system's resolver (a chroot without /etc/hosts)
    with mock.patch("socket.getaddrinfo", side_effect=socket.gaierror(-2, "Name or service not known")):
        assert resolve_plc("Localhost.", 8000) == ("127.0.0.1", 8000)
        assert resolve_plc("plc.localhost", 8001) == ("127.0.0.1", 8001)
        with pytest.raises(StationError, match="cannot resolve PLC host 'plc.lab'"):
            resolve_plc("plc.lab", 8000)
    with pytest.raises(StationError, match="cannot resolve PLC host 'no-such-plc.invalid'"):
        resolve_plc("no-such-plc.invalid", 8000)


def _read_camera(url: str, seconds: float = 1.5, expect=(320, 240)):
    meter = DeviceMeter()
    src = MjpegStreamSource(url, latency_s=0.1, expect_size=expect).start()  # as open() does
    cam = Metered(src, meter, "camera")
    frames = 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        frames += cam.read(time.monotonic()) is not None
        time.sleep(0.005)
    src.close()
    return meter.devices["camera"], frames, src


@pytest.mark.parametrize("behaviour, why", [
    ("huge-jpeg", "a 12000×12000 frame, but the calibration is for 320×240 (not decoded)"),
    ("wrong-size", "a 320×240 frame, but the calibration is for 640×480"),
    ("no-boundary", "no MJPEG frame boundary"),
    ("slowloris", ""),
    ("silent", ""),
    ("closing", "stream"),      # "the camera closed the stream" or "stream broke: … reset …"
    ("syn-drop", ""),
])
def test_bad_camera_never_stalls_a_read(bad, behaviour, why):
    fig, frames, src = _read_camera(bad.url(behaviour), expect=(640, 480) if behaviour == "wrong-size" else (320, 240))
    assert fig.worst_own_s <= CALL_LIMIT_S, (behaviour, fig)
    assert frames == 0
    assert why in src.error, (behaviour, src.error)
    if behaviour in ("huge-jpeg", "wrong-size"):
        assert src.rejected >= 1


def test_oversized_jpeg_is_refused_by_its_header_without_a_size_expectation():
    big = declared_size(small_jpeg(), 12000, 12000)
    assert jpeg_size(big) == (12000, 12000) and jpeg_size(small_jpeg(64, 48)) == (64, 48)
    assert jpeg_size(b"not a jpeg") is None
    src = MjpegStreamSource("http://127.0.0.1:1/x", max_pixels=1600 * 1200)
    t0 = time.process_time()
    src._accept(big, None)
    assert time.process_time() - t0 < 0.01 and src.rejected == 1 and "not decoded" in src.error


def test_overrun_guard_stops_every_agv_and_names_the_device():
    meter = DeviceMeter()
    stopped: list[str] = []
    guard = OverrunGuard(meter, lambda: stopped.append("STOP all"), limit_s=0.1)

    class Slow:
        def poll(self):
            time.sleep(0.15)   # blocked in the device: the loop's own time, on any load

    class Quick:
        def read(self):
            return None

    plc, cam = Metered(Slow(), meter, "PLC 127.0.0.1:8000"), Metered(Quick(), meter, "camera")
    guard.begin()
    cam.read()
    assert guard.end() is None and not stopped
    guard.begin()
    cam.read()
    plc.poll()
    over = guard.end()
    assert over is not None and stopped == ["STOP all"]
    assert over.device == "PLC 127.0.0.1:8000" and over.device_s >= 0.15 and over.tick_s >= 0.15
    assert "PLC 127.0.0.1:8000" in over.describe()


class BadServers:
    """BadServer instances in a process of their own (their threads must not compete with
    the loop for this process's interpreter lock: a real device is another machine)."""

    def __init__(self, specs: list[tuple[str, str]]) -> None:
        args = [f"{k}:{b}" for k, b in specs]
        self.proc = subprocess.Popen([sys.executable, __file__, *args], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)
        self.ports: dict[tuple[str, str], int] = {}
        for _ in specs:
            kind, behaviour, port = self.proc.stdout.readline().split()
            self.ports[(kind, behaviour)] = int(port)

    def url(self, behaviour: str) -> str:
        return f"http://127.0.0.1:{self.ports[('camera', behaviour)]}/stream.mjpg"

    def close(self) -> None:
        self.proc.stdin.close()   # the server process ends when its stdin does
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


PLC_KINDS = ("streaming", "silent", "half", "closing", "slowloris", "syn-drop")
CAMERA_KINDS = ("huge-jpeg", "wrong-size", "no-boundary", "slowloris", "silent", "closing", "syn-drop")


@pytest.fixture(scope="module")
def bad():
    servers = BadServers([("plc", b) for b in PLC_KINDS] + [("camera", b) for b in CAMERA_KINDS])
    yield servers
    servers.close()


def _serve_forever(specs: list[str]) -> None:
    servers = []
    for spec in specs:
        kind, behaviour = spec.split(":")
        servers.append(BadServer(kind, behaviour))
        print(kind, behaviour, servers[-1].port, flush=True)
    sys.stdin.read()
    for srv in servers:
        srv.close()


if __name__ == "__main__":
    _serve_forever(sys.argv[1:])
