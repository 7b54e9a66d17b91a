"""MJPEG over HTTP: the stream format of IP cameras (Axis, mjpg-streamer, ESP32-CAM, …).

Two halves:

* `MjpegStreamSource` — a camera source for `pipeless run` on hardware. It reads a
  ``multipart/x-mixed-replace`` stream from a non-blocking socket, so the control loop never
  waits for a frame (cv2.VideoCapture would block in read() for up to a frame period and
  queue stale frames when the loop falls behind). Each `read(now)` takes whatever bytes have
  arrived, keeps only the newest complete JPEG and decodes that one: a lagging loop gets the
  freshest image, never a backlog. Frames are stamped with their capture instant: from the
  part's ``X-Timestamp`` header when the camera sends one (mjpg-streamer does, and so does
  `MjpegServer`), else `now - latency_s` (the camera's exposure-to-arrival delay, given in
  the plant file). A dropped connection is retried once a second; meanwhile read() returns None and
  odometry bridges the gap.
* `MjpegServer` — a small threaded HTTP server that streams the JPEGs handed to `publish()`
  to every client (`pipeless sim serve` uses it for the simulated ceiling camera; the stream
  is also readable by cv2.VideoCapture("http://…"), VLC or a browser, like a real IP camera).
"""

from __future__ import annotations

import errno
import re
import select
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import urlsplit

import cv2
import numpy as np

from .sources import Frame, SourceError

BOUNDARY = "pipelessframe"
MAX_BUFFER = 16 * 1024 * 1024  # a stream that never shows a boundary is not MJPEG
RECONNECT_S = 1.0


def parse_http_url(url: str) -> tuple[str, int, str]:
    """(host, port, path) of an http:// URL; SourceError when it is not one."""
    parts = urlsplit(url)
    if parts.scheme != "http" or not parts.hostname:
        raise SourceError(f"camera source {url!r}: expected http://HOST[:PORT]/PATH")
    try:
        port = parts.port or 80
    except ValueError:
        raise SourceError(f"camera source {url!r}: bad port") from None
    path = parts.path or "/"
    if parts.query:
        path += "?" + parts.query
    return parts.hostname, port, path


class MjpegStreamSource:
    """Non-blocking reader of an MJPEG-over-HTTP stream (see the module docstring)."""

    def __init__(self, url: str, *, latency_s: float = 0.1, clock=None) -> None:
        self.url = url
        self.host, self.port, self.path = parse_http_url(url)
        self.latency_s = float(latency_s)
        self.clock = clock
        self.frames = 0
        self.skipped = 0        # complete frames superseded by a newer one before decoding
        self.reconnects = 0
        self._sock: socket.socket | None = None
        self._buf = b""
        self._boundary: bytes | None = None
        self._headers_done = False
        self._next_retry = 0.0
        self._part_stamp: float | None = None
        self.error = ""

    # -- setup -------------------------------------------------------------------------------
    def open(self, timeout_s: float = 5.0) -> "MjpegStreamSource":
        """Connect and wait (blocking, at setup only) for the first frame; SourceError
        naming the URL and the cause when there is none within timeout_s."""
        deadline = time.monotonic() + timeout_s
        self._connect()
        while time.monotonic() < deadline:
            if self._sock is not None:
                select.select([self._sock], [], [], 0.05)
            jpeg = self._pump()
            if self.error:
                raise SourceError(f"camera source {self.url}: {self.error}")
            if jpeg is not None:
                return self
        raise SourceError(f"camera source {self.url}: connected, but no MJPEG frame within {timeout_s:g} s")

    def _connect(self) -> None:
        self._close_sock()
        self._buf, self._boundary, self._headers_done, self.error = b"", None, False, ""
        try:
            sock = socket.create_connection((self.host, self.port), timeout=2.0)
        except OSError as exc:
            self.error = f"cannot connect to {self.host}:{self.port}: {exc.strerror or exc}"
            return
        sock.sendall(f"GET {self.path} HTTP/1.0\r\nHost: {self.host}\r\n"
                     f"User-Agent: pipeless\r\n\r\n".encode())
        sock.setblocking(False)
        self._sock = sock

    def _close_sock(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
            self._sock = None

    # -- stream parsing ----------------------------------------------------------------------
    def _pump(self) -> bytes | None:
        """Take what has arrived; return the newest complete JPEG (or None)."""
        if self._sock is None:
            return None
        while True:
            try:
                chunk = self._sock.recv(262144)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
                    break
                self.error = f"stream broke: {exc.strerror or exc}"
                self._close_sock()
                break
            if not chunk:
                self.error = "the camera closed the stream"
                self._close_sock()
                break
            self._buf += chunk
            if len(self._buf) > MAX_BUFFER:
                self.error = "no MJPEG frame boundary in 16 MB of data (not an MJPEG stream?)"
                self._close_sock()
                return None
        if not self._headers_done and not self._parse_headers():
            return None
        newest = None
        while True:
            jpeg = self._next_part()
            if jpeg is None:
                break
            if newest is not None:
                self.skipped += 1
            newest = jpeg
        return newest

    def _parse_headers(self) -> bool:
        end = self._buf.find(b"\r\n\r\n")
        if end < 0:
            return False
        head = self._buf[:end].decode("latin-1")
        self._buf = self._buf[end + 4:]
        lines = head.split("\r\n")
        status = lines[0].split()
        if len(status) < 2 or not status[0].startswith("HTTP/"):
            self.error = f"not an HTTP server (first line {lines[0][:60]!r})"
            self._close_sock()
            return False
        if status[1] != "200":
            self.error = f"HTTP {' '.join(status[1:])}"
            self._close_sock()
            return False
        ctype = ""
        for ln in lines[1:]:
            k, _, v = ln.partition(":")
            if k.strip().lower() == "content-type":
                ctype = v.strip()
        m = re.search(r'boundary="?([^";]+)"?', ctype)
        if "multipart" not in ctype.lower() or not m:
            self.error = f"not an MJPEG stream (Content-Type {ctype or 'missing'!r})"
            self._close_sock()
            return False
        b = m.group(1)
        self._boundary = (b if b.startswith("--") else "--" + b).encode()
        self._headers_done = True
        return True

    def _next_part(self) -> bytes | None:
        assert self._boundary is not None
        start = self._buf.find(self._boundary)
        if start < 0:
            return None
        hdr_end = self._buf.find(b"\r\n\r\n", start)
        if hdr_end < 0:
            return None
        headers = self._buf[start:hdr_end].decode("latin-1").lower()
        body0 = hdr_end + 4
        m = re.search(r"content-length:\s*(\d+)", headers)
        if m:
            body1 = body0 + int(m.group(1))
            if len(self._buf) < body1:
                return None
        else:  # no length: the part ends at the next boundary
            nxt = self._buf.find(self._boundary, body0)
            if nxt < 0:
                return None
            body1 = nxt
        jpeg = self._buf[body0:body1]
        self._buf = self._buf[body1:]
        m = re.search(r"x-timestamp:\s*([0-9.]+)", headers)
        self._part_stamp = float(m.group(1)) if m else None
        return jpeg

    # -- CameraSource ------------------------------------------------------------------------
    def read(self, now: float | None = None) -> Frame | None:
        if now is None:
            now = self.clock.now() if self.clock is not None else time.monotonic()
        if self._sock is None:
            if now < self._next_retry:
                return None
            self._next_retry = now + RECONNECT_S
            self.reconnects += 1
            self._connect()
            return None
        jpeg = self._pump()
        if jpeg is None:
            return None
        img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            return None  # a corrupt frame is a dropped frame
        self.frames += 1
        return Frame(img, now - self._age(), self.frames - 1, self.url)

    def _age(self) -> float:
        """How long ago the newest frame was captured. Cameras that stamp their parts
        (``X-Timestamp: <epoch s>``, as mjpg-streamer does) tell us, which stays right when
        this loop reads late; otherwise the plant file's latency_s is all we know."""
        stamp = self._part_stamp
        if stamp is not None:
            age = time.time() - stamp
            if 0.0 <= age <= 2.0:   # a camera clock far off is ignored, not trusted
                return age
        return self.latency_s

    def close(self) -> None:
        self._close_sock()


class MjpegServer:
    """Streams the newest published JPEG to every HTTP client (its own threads: a server)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, path: str = "/") -> None:
        self.path = path
        self._cond = threading.Condition()
        self._jpeg: bytes | None = None
        self._stamp = 0.0
        self._seq = 0
        self._stop = False
        self.clients = 0
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.0"

            def log_message(self, *args) -> None:  # quiet: this is a test fixture too
                pass

            def do_GET(self) -> None:  # noqa: N802 (http.server API)
                if self.path.split("?")[0] not in (server.path, server.path.rstrip("/") or "/"):
                    self.send_error(404, f"the stream is at {server.path}")
                    return
                self.send_response(200)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                server.clients += 1
                seen = -1
                try:
                    while True:
                        with server._cond:
                            server._cond.wait_for(lambda: server._stop or server._seq != seen, 1.0)
                            if server._stop:
                                return
                            if server._seq == seen or server._jpeg is None:
                                continue
                            seen, jpeg, stamp = server._seq, server._jpeg, server._stamp
                        self.wfile.write(f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                                         f"Content-Length: {len(jpeg)}\r\n"
                                         f"X-Timestamp: {stamp:.6f}\r\n\r\n".encode())
                        self.wfile.write(jpeg)
                        self.wfile.write(b"\r\n")
                        self.wfile.flush()
                except (BrokenPipeError, ConnectionResetError, OSError):
                    return

        try:
            self._httpd = ThreadingHTTPServer((host, port), Handler)
        except OSError as exc:
            raise SourceError(f"camera stream server: cannot listen on {host}:{port}: "
                              f"{exc.strerror or exc}") from None
        self._httpd.daemon_threads = True
        self.host, self.port = self._httpd.server_address[:2]
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="mjpeg-server",
                                        daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}{self.path}"

    def publish(self, jpeg: bytes, captured: float | None = None) -> None:
        """Stream `jpeg`; `captured` is its capture instant (epoch s, default now), sent as
        the part's X-Timestamp header."""
        with self._cond:
            self._jpeg = jpeg
            self._stamp = time.time() if captured is None else captured
            self._seq += 1
            self._cond.notify_all()

    def publish_image(self, image: np.ndarray, quality: int = 85, captured: float | None = None) -> int:
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise SourceError("camera stream server: JPEG encoding failed")
        self.publish(buf.tobytes(), captured)
        return len(buf)

    def close(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=2)
