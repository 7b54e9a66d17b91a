"""The local stop channel of a running `pipeless run`, through which `pipeless stop` stops it.

A run holds its robots' links (a serial port can be opened once), so another process cannot
send them STOP itself: it asks the run. Every `pipeless run` listens on a Unix-domain socket

    RUNTIME/pipeless/stop-KEY-PID.sock

RUNTIME is $XDG_RUNTIME_DIR, else /tmp/pipeless-UID; KEY is the first 16 hex digits of the
SHA-256 of the plant file's real path (so every run of one plant is found from the plant
file alone); PID is the run's process id (several simulated runs of one plant may go on at
once). The directory is made mode 0700 and every caller's user id is checked against the
run's (SO_PEERCRED): only the user who started the run can stop it.

The exchange is JSON lines. The client sends {"cmd": "stop"}; the run answers at once
{"state": "stopping", "pid": PID} and asks its RunControl to stop (the loop sends STOP to
every AGV at its next tick and ends resumable, as Ctrl-C does), then, once its loop has
ended and the robots have been stopped, {"state": "ended", "status": ..., "message": ...,
"journal": ...}. A socket whose run died (connection refused) is removed by the next
client that finds it.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import socket
import struct
import threading
import time
from pathlib import Path

from .run_control import RunControl

STOP_REASON = "stopped by `pipeless stop`"
_ACCEPT_POLL_S = 0.2
_REQUEST_TIMEOUT_S = 2.0


class StopChannelError(Exception):
    """The channel's directory or socket cannot be used."""

    exit_code = 3


def runtime_dir() -> Path:
    base = os.environ.get("XDG_RUNTIME_DIR")
    return Path(base) / "pipeless" if base else Path(f"/tmp/pipeless-{os.getuid()}")


def plant_key(plant_file: str | Path) -> str:
    return hashlib.sha256(str(Path(plant_file).resolve()).encode()).hexdigest()[:16]


def _private_dir() -> Path:
    d = runtime_dir()
    d.mkdir(parents=True, exist_ok=True, mode=0o700)
    st = d.stat()
    if st.st_uid != os.getuid():
        raise StopChannelError(f"{d}: the stop channel's directory belongs to another user")
    if st.st_mode & 0o077:
        os.chmod(d, 0o700)
    return d


def _peer_uid(conn: socket.socket) -> int:
    creds = conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    return struct.unpack("3i", creds)[1]


def _send(conn: socket.socket, obj: dict) -> None:
    try:
        conn.sendall((json.dumps(obj) + "\n").encode())
    except OSError:
        pass   # the asking process went away; the run stops all the same


class StopChannel:
    """What one run listens on (module docstring). open() starts its server thread;
    finish() answers every client still waiting and removes the socket."""

    def __init__(self, path: Path, sock: socket.socket, control: RunControl) -> None:
        self.path = path
        self._sock = sock
        self._control = control
        self._waiting: list[socket.socket] = []
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="stop-channel", daemon=True)
        self._thread.start()

    @classmethod
    def open(cls, plant_file: str | Path, control: RunControl) -> "StopChannel":
        path = _private_dir() / f"stop-{plant_key(plant_file)}-{os.getpid()}.sock"
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            if path.exists():
                path.unlink()     # our own pid: a leftover of a process that had it before
            sock.bind(str(path))
            sock.listen(4)
        except OSError as exc:
            sock.close()
            raise StopChannelError(f"{path}: cannot open the stop channel: {exc.strerror or exc}") from None
        sock.settimeout(_ACCEPT_POLL_S)
        return cls(path, sock, control)

    def _serve(self) -> None:
        while not self._closed.is_set():
            try:
                conn, _ = self._sock.accept()
            except socket.timeout:
                continue
            except OSError:
                return
            self._handle(conn)

    def _handle(self, conn: socket.socket) -> None:
        conn.settimeout(_REQUEST_TIMEOUT_S)
        try:
            if _peer_uid(conn) != os.getuid():
                _send(conn, {"state": "refused", "message": "only the user who started the run can stop it"})
                conn.close()
                return
            line = conn.makefile("rb").readline(256)
            request = json.loads(line or b"null")
        except (OSError, ValueError):
            conn.close()
            return
        if not isinstance(request, dict) or request.get("cmd") != "stop":
            _send(conn, {"state": "refused", "message": f"unknown request {request!r}; send {{\"cmd\": \"stop\"}}"})
            conn.close()
            return
        self._control.request_stop(STOP_REASON)
        _send(conn, {"state": "stopping", "pid": os.getpid()})
        with self._lock:
            if self._closed.is_set():
                conn.close()
            else:
                self._waiting.append(conn)

    def finish(self, status: str, message: str, journal: str | None = None) -> None:
        """The run is over (its robots stopped): tell the waiting clients, close the channel."""
        self._closed.set()
        with self._lock:
            waiting, self._waiting = self._waiting, []
        for conn in waiting:
            _send(conn, {"state": "ended", "status": status, "message": message, "journal": journal})
            conn.close()
        self._sock.close()
        self._thread.join(timeout=2 * _ACCEPT_POLL_S + 1.0)
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass


def stop_runs(plant_file: str | Path, timeout_s: float = 10.0) -> list[dict]:
    """Ask every run of this plant to stop; wait up to timeout_s for each to end. One dict
    per run found: {"pid", "socket", "state" ("ended" | "stopping" when it did not end in
    time | "refused"), and the run's "status", "message", "journal" once ended}."""
    d = runtime_dir()
    if not d.is_dir():
        return []
    out = []
    for path in sorted(d.glob(f"stop-{plant_key(plant_file)}-*.sock")):
        res = _stop_one(path, timeout_s)
        if res is not None:
            out.append(res)
    return out


def _stop_one(path: Path, timeout_s: float) -> dict | None:
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    conn.settimeout(_REQUEST_TIMEOUT_S)
    try:
        conn.connect(str(path))
    except OSError as exc:
        conn.close()
        if exc.errno in (errno.ECONNREFUSED, errno.ENOENT):
            try:
                path.unlink()   # its run died without closing it
            except FileNotFoundError:
                pass
            return None
        raise StopChannelError(f"{path}: cannot reach the run: {exc.strerror or exc}") from None
    pid = path.stem.rsplit("-", 1)[-1]
    res: dict = {"pid": int(pid) if pid.isdigit() else None, "socket": str(path), "state": "stopping"}
    try:
        conn.sendall(b'{"cmd": "stop"}\n')
        reader = conn.makefile("rb")
        deadline = time.monotonic() + timeout_s
        while True:
            conn.settimeout(max(0.05, deadline - time.monotonic()))
            line = reader.readline(4096)
            if not line:
                break
            msg = json.loads(line)
            res.update(msg)
            if msg.get("state") in ("ended", "refused"):
                break
    except socket.timeout:
        pass     # it asked the run to stop; the run did not end in time (state stays "stopping")
    except (OSError, ValueError) as exc:
        res["message"] = f"the run's answer was cut off: {exc}"
    finally:
        conn.close()
    return res
