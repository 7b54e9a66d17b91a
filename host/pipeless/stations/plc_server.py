"""A simulated plant PLC: a small real TCP server on localhost speaking the device commands.

It lets the `plc-tcp` driver be tested against a real socket. It runs its own accept loop
in a thread (a real-time server, which the team rules allow) and uses the wall clock.

Device behaviour: valves open for arg1 ms; the doser runs for arg1 ms; motors move to
position arg1 at `motor_speed` units/s from where they are; magnets release at once.
A device is busy while it acts; a new command to a busy device is answered BUSY.
Faults: `faults[device] = "fail"` (answers FAULT), `"stuck"` (stays busy forever),
`"drop"` (closes the connection without replying), `"garbage"` (replies with junk bytes).
"""

from __future__ import annotations

import socket
import threading
from dataclasses import dataclass, field

from ..model.clock import plant_monotonic
from .base import ACTIONS_BY_DEVICE
from .framing import BAD_ACTION, BAD_DEVICE, BUSY, FAULT, OK, Framing, Reply, StationError


@dataclass
class PlcSimServer:
    framing: Framing = field(default_factory=Framing)
    host: str = "127.0.0.1"
    port: int = 0  # 0 = any free port; read `.port` after start()
    motor_speed: float = 100.0  # position units per second
    faults: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.log: list[tuple[float, int, str, int, int]] = []  # accepted commands
        self.connections = 0
        self._busy_until: dict[int, float] = {}
        self._position: dict[int, float] = {}
        self._lock = threading.Lock()
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def start(self) -> "PlcSimServer":
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((self.host, self.port))
        self._sock.listen(16)
        self._sock.settimeout(0.05)
        self.port = self._sock.getsockname()[1]
        self._thread = threading.Thread(target=self._serve, name="plc-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread:
            self._thread.join(timeout=2)
        if self._sock:
            self._sock.close()

    def __enter__(self) -> "PlcSimServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def position(self, device: int) -> float:
        with self._lock:
            return self._position.get(device, 0.0)

    # -- server loop -----------------------------------------------------------------------
    def _serve(self) -> None:
        assert self._sock is not None
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (socket.timeout, OSError):
                continue
            with conn:
                self.connections += 1
                conn.settimeout(1.0)
                try:
                    self._handle(conn)
                except OSError:
                    pass

    def _handle(self, conn: socket.socket) -> None:
        buf = b""
        while not self.framing.request_complete(buf):
            chunk = conn.recv(256)
            if not chunk:
                return
            buf += chunk
        try:
            req = self.framing.decode_request(buf)
        except StationError as exc:
            conn.sendall(self.framing.encode_reply(Reply(BAD_ACTION, False, str(exc))))
            return
        fault = self.faults.get(req.device)
        if fault == "drop":
            return
        if fault == "garbage":
            conn.sendall(b"\xff" * 7 + b"\n")
            return
        conn.sendall(self.framing.encode_reply(self._apply(req, fault)))

    def _apply(self, req, fault) -> Reply:
        now = plant_monotonic()
        allowed = ACTIONS_BY_DEVICE.get(req.device)
        if allowed is None or req.device == 0:
            return Reply(BAD_DEVICE)
        with self._lock:
            busy = self._busy_until.get(req.device, 0.0) > now
            if req.action == "status":
                return Reply(OK, busy)
            if req.action not in allowed:
                return Reply(BAD_ACTION)
            if fault == "fail":
                return Reply(FAULT)
            if busy:
                return Reply(BUSY)
            self.log.append((now, req.device, req.action, req.arg1, req.arg2))
            if fault == "stuck":
                self._busy_until[req.device] = float("inf")
            elif req.action in ("open", "dose"):
                self._busy_until[req.device] = now + req.arg1 / 1000.0
            elif req.action == "move":
                dist = abs(req.arg1 - self._position.get(req.device, 0.0))
                self._position[req.device] = float(req.arg1)
                self._busy_until[req.device] = now + dist / self.motor_speed
            return Reply(OK, req.action != "release")
