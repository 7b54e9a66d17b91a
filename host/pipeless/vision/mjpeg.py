"""MJPEG over HTTP: the stream format of IP cameras (Axis, mjpg-streamer, ESP32-CAM, …).

Two halves:

* `MjpegStreamSource` — a camera source for `pipeless run` on hardware. A worker thread
  owns the socket: it connects (and reconnects once a second after the stream drops),
  reads the ``multipart/x-mixed-replace`` stream, keeps only the newest complete JPEG, checks
  its size in the JPEG header *before* decoding it (a frame that is not the calibrated size,
  or larger than `max_pixels`, is rejected undecoded: a 12000² image would take seconds and
  most of a gigabyte) and decodes it. `read(now)` only takes the newest decoded frame (or
  None) — it never touches the network or a decoder, so no camera can stall the control loop.
  Every byte count is capped (response headers, part headers, part bodies, a stream without
  boundaries). Frames are stamped with their capture instant: from the part's
  ``X-Timestamp`` header when the camera sends one (mjpg-streamer does, and so does
  `MjpegServer`), else arrival − `latency_s` (the camera's exposure-to-arrival delay, given
  in the plant file).
* `MjpegServer` — a small threaded HTTP server that streams the JPEGs handed to `publish()`
  to every client (`pipeless sim serve` uses it for the simulated ceiling camera; the stream
  is also readable by cv2.VideoCapture("http://…"), VLC or a browser, like a real IP camera).
"""

from __future__ import annotations

import re
import select
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import urlsplit

import cv2
import numpy as np

from ..model.clock import on_shared_clock, plant_epoch, plant_monotonic
from .sources import Frame, SourceError

BOUNDARY = "pipelessframe"
MAX_HEADER_BYTES = 16384            # HTTP response head, and each part's head
MAX_PART_BYTES = 16 * 1024 * 1024   # a JPEG part (a stream that never shows a boundary is not MJPEG)
MAX_PIXELS = 4096 * 4096            # without a calibrated size, no frame decodes to more
RECONNECT_S = 1.0
CONNECT_TIMEOUT_S = 1.0
STREAM_BUFFER_BYTES = 64 * 1024   # socket buffers of a stream: less than a frame, never seconds of them
RECV_CHUNK = 262144

# JPEG start-of-frame markers (baseline, progressive, lossless, …) carry height and width.
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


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


def jpeg_size(data: bytes | bytearray | memoryview) -> tuple[int, int] | None:
    """(width, height) from a JPEG's frame header, without decoding; None if not a JPEG."""
    if len(data) < 4 or data[0] != 0xFF or data[1] != 0xD8:
        return None
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:          # fill byte
            i += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            i += 2
            continue
        seg = (data[i + 2] << 8) | data[i + 3]
        if marker in _SOF:
            if i + 9 > len(data):
                return None
            h = (data[i + 5] << 8) | data[i + 6]
            w = (data[i + 7] << 8) | data[i + 8]
            return (w, h)
        if marker == 0xDA or seg < 2:  # scan data before any frame header: broken
            return None
        i += 2 + seg
    return None


class MjpegStreamSource:
    """Reader of an MJPEG-over-HTTP stream with its own worker thread (module docstring).

    `expect_size` (width, height): the calibrated frame size; other sizes are rejected by
    header. `max_pixels` caps the decoded size when no size is expected."""

    def __init__(self, url: str, *, latency_s: float = 0.1, clock=None,
                 expect_size: tuple[int, int] | None = None, max_pixels: int = MAX_PIXELS) -> None:
        self.url = url
        self.host, self.port, self.path = parse_http_url(url)
        self.latency_s = float(latency_s)
        self.clock = clock
        self.expect_size = expect_size
        self.max_pixels = int(max_pixels)
        # No JPEG part is larger than its raw pixels: the byte cap follows the calibrated size.
        w, h = expect_size or (0, 0)
        self.max_part_bytes = min(MAX_PART_BYTES, max(1 << 20, 3 * w * h))
        self.frames = 0         # frames handed to the loop
        self.skipped = 0        # complete frames superseded by a newer one before the loop took them
        self.rejected = 0       # frames refused by their header (size) or undecodable
        self.reconnects = 0
        self.error = ""         # the last problem (connection, stream, frame), for messages
        self._lock = threading.Lock()
        self._newest: tuple[np.ndarray, float, float] | None = None  # image, arrival (monotonic), age then
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None
        self._fatal = ""        # the camera answered, but not as an MJPEG camera

    # -- setup -------------------------------------------------------------------------------
    def open(self, timeout_s: float = 5.0) -> "MjpegStreamSource":
        """Start the worker and wait (at setup only) for the first frame; SourceError naming
        the URL and the cause when there is none within timeout_s."""
        self.start()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                ready = self._newest is not None
            if ready:
                return self
            if self._fatal or (self.error and self.reconnects == 0 and self._sock is None
                               and self.error.startswith("cannot connect")):
                why = self._fatal or self.error
                self.close()
                raise SourceError(f"camera source {self.url}: {why}")
            time.sleep(0.02)
        why = self.error or f"connected, but no MJPEG frame within {timeout_s:g} s"
        self.close()
        raise SourceError(f"camera source {self.url}: {why}")

    def start(self) -> "MjpegStreamSource":
        """Start the worker (open() does; read() would on first use)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name=f"camera {self.url}", daemon=True)
            self._thread.start()
        return self

    # -- the worker ----------------------------------------------------------------------------
    def _work(self) -> None:
        first = True
        while not self._stop.is_set():
            if not first:
                self.reconnects += 1
            first = False
            try:
                self._stream()
            except OSError as exc:
                if not self._stop.is_set():   # (closing the source breaks the stream too)
                    self.error = f"stream broke: {exc.strerror or exc}"
            except _StreamError as exc:
                self.error = str(exc)
            finally:
                self._close_sock()
            if self._fatal:
                return
            self._stop.wait(RECONNECT_S)

    def _stream(self) -> None:
        try:
            sock = socket.create_connection((self.host, self.port), timeout=CONNECT_TIMEOUT_S)
        except OSError as exc:
            raise _StreamError(f"cannot connect to {self.host}:{self.port}: {exc.strerror or exc}") from None
        self._sock = sock
        # A small receive buffer: a reader that falls behind makes the camera skip frames
        # (as cameras do for slow clients) instead of queueing seconds of old ones in TCP.
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, STREAM_BUFFER_BYTES)
        sock.sendall(f"GET {self.path} HTTP/1.0\r\nHost: {self.host}\r\n"
                     f"User-Agent: pipeless\r\n\r\n".encode())
        sock.setblocking(False)
        buf = bytearray()
        boundary: bytes | None = None
        scanned = 0              # bytes of buf known to hold no part end
        while not self._stop.is_set():
            readable, _, _ = select.select([sock], [], [], 0.1)
            if not readable:
                continue
            try:
                chunk = sock.recv(RECV_CHUNK)
            except (BlockingIOError, InterruptedError):
                continue
            if not chunk:
                raise _StreamError("the camera closed the stream")
            buf += chunk
            if boundary is None:
                boundary = self._response_head(buf)
                if boundary is None:
                    continue
                scanned = 0
            newest, scanned = self._parts(buf, boundary, scanned)
            if newest is not None:
                self._accept(*newest)

    def _response_head(self, buf: bytearray) -> bytes | None:
        end = buf.find(b"\r\n\r\n")
        if end < 0:
            if len(buf) > MAX_HEADER_BYTES:
                raise _StreamError(f"no end of the HTTP response head in {len(buf)} bytes")
            return None
        lines = bytes(buf[:end]).decode("latin-1").split("\r\n")
        del buf[:end + 4]
        status = lines[0].split()
        if len(status) < 2 or not status[0].startswith("HTTP/"):
            self._fatal = f"not an HTTP server (first line {lines[0][:60]!r})"
            raise _StreamError(self._fatal)
        if status[1] != "200":
            self._fatal = f"HTTP {' '.join(status[1:])}"
            raise _StreamError(self._fatal)
        ctype = ""
        for ln in lines[1:]:
            k, _, v = ln.partition(":")
            if k.strip().lower() == "content-type":
                ctype = v.strip()
        m = re.search(r'boundary="?([^";]+)"?', ctype)
        if "multipart" not in ctype.lower() or not m:
            self._fatal = f"not an MJPEG stream (Content-Type {ctype or 'missing'!r})"
            raise _StreamError(self._fatal)
        b = m.group(1)
        return (b if b.startswith("--") else "--" + b).encode()

    def _parts(self, buf: bytearray, boundary: bytes, scanned: int):
        """Cut every complete part off `buf`; (newest (jpeg, camera stamp) or None, scanned).

        `scanned`: how far `buf` was already searched without finding what the parse waits
        for (the boundary that starts a part, or, in a part without Content-Length, the one
        that ends it); searches resume there, so a long part costs linear time."""
        newest = None
        while True:
            start = buf.find(boundary)
            if start < 0:
                if len(buf) > self.max_part_bytes:
                    raise _StreamError(f"no MJPEG frame boundary in {len(buf) >> 10} kB of data")
                return newest, 0
            hdr_end = buf.find(b"\r\n\r\n", start)
            if hdr_end < 0:
                if len(buf) - start > MAX_HEADER_BYTES:
                    raise _StreamError("an MJPEG part head longer than 16 kB")
                return newest, 0
            headers = bytes(buf[start:hdr_end]).decode("latin-1").lower()
            body0 = hdr_end + 4
            m = re.search(r"content-length:\s*(\d+)", headers)
            if m:
                length = int(m.group(1))
                if length > self.max_part_bytes:
                    raise _StreamError(f"an MJPEG part of {length} bytes (limit {self.max_part_bytes})")
                body1 = body0 + length
                if len(buf) < body1:
                    return newest, 0
            else:  # no length: the part ends at the next boundary
                nxt = buf.find(boundary, max(body0, scanned - len(boundary)))
                if nxt < 0:
                    if len(buf) - body0 > self.max_part_bytes:
                        raise _StreamError(f"an MJPEG part longer than {self.max_part_bytes >> 10} kB")
                    return newest, len(buf)
                body1 = nxt
            if newest is not None:
                self.skipped += 1
            stamp = re.search(r"x-timestamp:\s*([0-9.]+)", headers)
            newest = (bytes(buf[body0:body1]), float(stamp.group(1)) if stamp else None)
            del buf[:body1]
            scanned = 0

    def _accept(self, jpeg: bytes, stamp: float | None) -> None:
        """Check the newest JPEG by its header, decode it, offer it to the loop."""
        arrival = plant_monotonic()
        size = jpeg_size(jpeg)
        if size is None:
            self.rejected += 1
            self.error = "a part that is not a JPEG"
            return
        w, h = size
        if self.expect_size is not None and (w, h) != tuple(self.expect_size):
            self.rejected += 1
            self.error = (f"a {w}×{h} frame, but the calibration is for "
                          f"{self.expect_size[0]}×{self.expect_size[1]} (not decoded)")
            return
        if w * h > self.max_pixels:
            self.rejected += 1
            self.error = f"a {w}×{h} frame, more than {self.max_pixels} pixels (not decoded)"
            return
        img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            self.rejected += 1   # a corrupt frame is a dropped frame
            return
        age = self.latency_s
        if stamp is not None:
            cam_age = plant_epoch() - stamp
            # A camera clock far off is ignored, not trusted; a simulated world on this
            # process's own clock is always right (a late frame is old, not fresh).
            if 0.0 <= cam_age <= 2.0 or (on_shared_clock() and cam_age >= 0.0):
                age = cam_age
        with self._lock:
            if self._newest is not None:
                self.skipped += 1
            self._newest = (img, arrival, age)

    def _close_sock(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            try:
                sock.close()
            except OSError:
                pass

    # -- CameraSource ------------------------------------------------------------------------
    def read(self, now: float | None = None) -> Frame | None:
        """The newest frame not yet read, or None; never waits."""
        if self._thread is None:
            self.start()
        with self._lock:
            newest, self._newest = self._newest, None
        if newest is None:
            return None
        img, arrival, age = newest
        mono = plant_monotonic()
        if now is None:
            now = self.clock.now() if self.clock is not None else mono
        self.frames += 1
        return Frame(img, now - (mono - arrival) - age, self.frames - 1, self.url)

    def close(self) -> None:
        self._stop.set()
        self._close_sock()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=CONNECT_TIMEOUT_S + 1.0)


class _StreamError(Exception):
    """The stream cannot go on; the worker reconnects (unless the server is no camera)."""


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
        self.missed = 0         # frames a client was not sent (it read slower than they came)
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
                # frames a slow client cannot take are skipped, not queued (see the reader)
                self.connection.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, STREAM_BUFFER_BYTES)
                seen = -1
                try:
                    while True:
                        with server._cond:
                            server._cond.wait_for(lambda: server._stop or server._seq != seen, 1.0)
                            if server._stop:
                                return
                            if server._seq == seen or server._jpeg is None:
                                continue
                            if seen >= 0:
                                server.missed += server._seq - seen - 1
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
            self._stamp = plant_epoch() if captured is None else captured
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
