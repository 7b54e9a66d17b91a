"""The `plc-tcp` station driver: the plant PLC's device commands over TCP.

As in the 2018 plant, every command is one short TCP connection (default port 8000):
connect, send one request, read one reply, close. The driver never blocks: sockets are
non-blocking and every `poll(handle, now)` advances each exchange as far as it can.

A device operation runs as:
1. the command exchange (open / move / dose / release); a non-OK reply fails it at once;
2. for timed actions (open, dose) the host waits the nominal time, then
3. status exchanges (action ``status``) every `status_period_s` until the PLC reports the
   device not busy. ``release`` is done when acknowledged.
Each operation fails with a clear message when `op.timeout_s` passes, when the PLC cannot be
reached (after `retries` attempts per exchange) or when it answers with an error.

Plant file::

    stations_driver: {type: plc-tcp, host: 192.168.1.10, port: 8000,
                      io_timeout_s: 1.0, status_period_s: 0.2, retries: 2,
                      framing: {kind: binary, request: ">BBHH", reply: ">BB"}}
"""

from __future__ import annotations

import errno
import select
import socket
import time
from dataclasses import dataclass, field

from ..model.host_address import ipv4_address
from .base import DONE, RUNNING, DeviceOp, OpResult, OpStatus, StationDriver, StationError
from .framing import OK, STATUS_TEXT, Framing, Reply, Request

RECV_CHUNK = 4096
STEP_READ_BYTES = 16384   # per poll: a PLC streaming garbage costs the loop at most this
STEP_READ_S = 0.002       # and at most this long (checked between reads)


class _Exchange:
    """One connection: connect → send request → read reply → close, non-blocking."""

    def __init__(self, addr: tuple[str, int], payload: bytes, framing: Framing, now: float,
                 io_timeout_s: float) -> None:
        self.addr = addr
        self.payload = payload
        self.framing = framing
        self.deadline = now + io_timeout_s
        self.reply: Reply | None = None
        self.error: str = ""
        self._buf = bytearray()
        self._sent = 0
        self._connected = False
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setblocking(False)
        rc = self.sock.connect_ex(addr)
        if rc == 0:
            self._connected = True
        elif rc not in (errno.EINPROGRESS, errno.EWOULDBLOCK, errno.EAGAIN):
            self._fail(f"cannot connect: {errno.errorcode.get(rc, rc)}")

    @property
    def finished(self) -> bool:
        return self.reply is not None or bool(self.error)

    def _fail(self, why: str) -> None:
        self.error = f"PLC at {self.addr[0]}:{self.addr[1]}: {why}"
        self.close()

    def close(self) -> None:
        try:
            self.sock.close()
        except OSError:
            pass

    def step(self, now: float) -> None:
        if self.finished:
            return
        if now > self.deadline:
            self._fail("no reply within the I/O timeout")
            return
        try:
            if not self._connected:
                _, writable, _ = select.select([], [self.sock], [], 0)
                if not writable:
                    return
                rc = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                if rc:
                    self._fail(f"cannot connect: {errno.errorcode.get(rc, rc)}")
                    return
                self._connected = True
            while self._sent < len(self.payload):
                n = self.sock.send(self.payload[self._sent:])
                if n <= 0:
                    return
                self._sent += n
            # Bounded per step: at most STEP_READ_BYTES and STEP_READ_S of reading, whatever
            # the PLC sends; a reply longer than the framing allows fails the exchange.
            end, budget_end = None, time.monotonic() + STEP_READ_S
            got = 0
            while got < STEP_READ_BYTES and time.monotonic() < budget_end:
                try:
                    chunk = self.sock.recv(RECV_CHUNK)
                except (BlockingIOError, InterruptedError):
                    return
                if not chunk:
                    end = self.framing.reply_end(self._buf)
                    if end is not None:
                        break
                    self._fail(f"connection closed after {len(self._buf)} reply bytes")
                    return
                got += len(chunk)
                scanned = len(self._buf)
                self._buf += chunk
                end = self.framing.reply_end(self._buf, scanned)
                if end is not None:
                    break
                if len(self._buf) > self.framing.max_reply_bytes:
                    self._fail(f"no complete reply in {len(self._buf)} bytes (the framing allows "
                               f"{self.framing.max_reply_bytes}; wrong framing or terminator?)")
                    return
            if end is None:
                return
            self._buf = self._buf[:end]
            self.reply = self.framing.decode_reply(bytes(self._buf))
            self.close()
        except BlockingIOError:
            return
        except StationError as exc:
            self._fail(str(exc))
        except OSError as exc:
            self._fail(exc.strerror or str(exc))


def resolve_plc(host: str, port: int) -> tuple[str, int]:
    """(IPv4 address, port) of the PLC; StationError naming the host when it has none."""
    try:
        return ipv4_address(host, port, socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise StationError(f"stations_driver.host: cannot resolve PLC host {host!r}: "
                           f"{getattr(exc, 'strerror', None) or exc}") from None


@dataclass
class _Op:
    op: DeviceOp
    started: float
    phase: str = "command"  # command | wait | status | done
    exchange: _Exchange | None = None
    attempts: int = 0
    next_status: float = 0.0
    result: OpResult | None = None


@dataclass
class PlcTcpDriver(StationDriver):
    host: str = "127.0.0.1"
    port: int = 8000
    framing: Framing = field(default_factory=Framing)
    io_timeout_s: float = 1.0
    status_period_s: float = 0.2
    retries: int = 2
    name: str = "plc-tcp"

    def __post_init__(self) -> None:
        self._ops: dict[int, _Op] = {}
        self._next = 1
        # Name resolution can block for seconds; it happens here, before the run, never in
        # a poll of the control loop.
        self.address = resolve_plc(self.host, self.port)

    @classmethod
    def from_config(cls, cfg: dict, where: str = "stations_driver") -> "PlcTcpDriver":
        cfg = dict(cfg)
        cfg.pop("type", None)
        known = {"host", "port", "framing", "io_timeout_s", "status_period_s", "retries", "positions"}
        unknown = set(cfg) - known
        if unknown:
            raise StationError(f"{where}: unknown keys {sorted(unknown)} (known: {sorted(known)})")
        try:
            return cls(host=str(cfg.get("host", "127.0.0.1")), port=int(cfg.get("port", 8000)),
                       framing=Framing(cfg.get("framing"), f"{where}.framing"),
                       io_timeout_s=float(cfg.get("io_timeout_s", 1.0)),
                       status_period_s=float(cfg.get("status_period_s", 0.2)),
                       retries=int(cfg.get("retries", 2)))
        except (TypeError, ValueError) as exc:
            raise StationError(f"{where}: {exc}") from None

    # -- StationDriver ---------------------------------------------------------------------
    def start(self, op: DeviceOp, now: float) -> int:
        handle = self._next
        self._next += 1
        run = _Op(op, now)
        self._ops[handle] = run
        self._begin(run, Request(op.device, op.action, op.arg1, op.arg2), now)
        return handle

    def poll(self, handle: int, now: float) -> OpResult:
        run = self._ops.get(handle)
        if run is None:
            raise StationError(f"plc-tcp driver: unknown operation handle {handle}")
        if run.result is None:
            self._advance(run, now)
        return run.result or RUNNING

    def close(self) -> None:
        for run in self._ops.values():
            if run.exchange:
                run.exchange.close()

    # -- internals -------------------------------------------------------------------------
    def _begin(self, run: _Op, req: Request, now: float) -> None:
        run.attempts += 1
        run.exchange = _Exchange(self.address, self.framing.encode_request(req),
                                 self.framing, now, self.io_timeout_s)

    def _fail(self, run: _Op, why: str) -> None:
        run.result = OpResult(OpStatus.FAILED, f"{run.op.describe()}: {why}")
        if run.exchange:
            run.exchange.close()

    def _advance(self, run: _Op, now: float) -> None:
        op = run.op
        if now - run.started > op.timeout_s:
            self._fail(run, f"timed out after {op.timeout_s:.1f} s (phase {run.phase})")
            return
        if run.phase == "wait":
            if now < run.next_status:  # the nominal time since the PLC acknowledged
                return
            run.phase, run.attempts = "status", 0
        if run.phase == "status" and run.exchange is None:
            if now < run.next_status:
                return
            self._begin(run, Request(op.device, "status"), now)
        ex = run.exchange
        assert ex is not None
        ex.step(now)
        if not ex.finished:
            return
        run.exchange = None
        if ex.error:
            if run.attempts <= self.retries:
                req = (Request(op.device, op.action, op.arg1, op.arg2) if run.phase == "command"
                       else Request(op.device, "status"))
                self._begin(run, req, now)
                return
            self._fail(run, ex.error)
            return
        reply = ex.reply
        assert reply is not None
        if reply.status != OK:
            text = reply.text or STATUS_TEXT.get(reply.status, f"status {reply.status}")
            self._fail(run, f"PLC answered error {reply.status} ({text})")
            return
        if run.phase == "command":
            run.attempts = 0
            if op.action == "release":
                run.result = DONE
            elif op.action in ("open", "dose"):
                run.phase, run.next_status = "wait", now + op.duration_s
            else:
                run.phase, run.next_status = "status", now + self.status_period_s
            return
        # status reply
        if reply.busy:
            run.attempts = 0
            run.next_status = now + self.status_period_s
        else:
            run.result = DONE
