"""The AGV client: handshake, telemetry, commands with ACK/NACK and retries, keep-alives.

Step-driven (ARCHITECTURE rule 4): `client.step(now)` reads the transport, handles what
arrived, resends what timed out and sends keep-alives. Nothing here sleeps or threads; the
caller's loop (pipeless.session) calls step() every few milliseconds, on simulated or wall
time alike.

Sessions. The handshake is HELLO with a fresh random nonce; the INFO answer carries the
session id the firmware chose. Every frame we send carries it in its trailer, and frames
from the robot that carry another session (a late answer to an earlier host, or someone
else's) are dropped (`stats.foreign_session`). The firmware's retry memory is per session,
so a new session can never have a command taken for a retry of an old one. Should the
firmware restart (EVENT BOOT, or NACK NO_SESSION) the client opens a new session by
itself; should another host take the robot over (NACK OLD_SESSION on our session) the
link dies with that message.

Exactly-once commands. The firmware re-ACKs, without re-executing, a command whose
(seq, msg_id) equals one it executed recently in this session. The client therefore
  * resends a command with its SAME seq until it is answered (bounded, then a clear failure),
  * keeps one command in flight at a time, and sends nothing else while it waits, so the
    commands the firmware remembers always include the one being retried. Its resends are
    the keep-alive meanwhile (every `keepalive_moving` s while the robot moves), which is
    why a command is bounded mainly by `command_timeout`: `max_attempts` (100) is only a
    cap on copies, 4 s of 40 ms keep-alive resends.
A DRIVE expires on the robot `drive_expiry` s after it arrives (protocol DRIVE.expiry_ms):
while the wheels are meant to turn, the keep-alive is the DRIVE again, not a PING.
Motions (MOVE, TURN, DOCK, UNDOCK) end with an EVENT carrying their seq. Should that EVENT
be lost, telemetry that shows the robot no longer in the motion's state for `event_grace`
seconds ends the command instead (marked `inferred`).
Signed links (protocol/SPEC.md, section 3 "Signed frames"): given the robot's `key`, the
client signs every frame, drops robot frames that are unsigned, badly signed or replayed
(`stats.bad_signature`), and refuses a robot whose INFO says it has no key (or, without a
key here, one that has a key: its plant file must name the key file).
"""

from __future__ import annotations

import math
import secrets
from collections import OrderedDict, deque
from dataclasses import dataclass
from typing import Any, Callable

from ..link.base import LinkError, Transport
from ..protocol import (MESSAGE_IDS, PARAMS, PROTOCOL_VERSION, Message, ProtocolError,
                        StreamDecoder, Trailer, VersionMismatch, default_codec, encode_frame,
                        enum_name, enum_value)
from ..protocol.signing import LinkSigner
from .command import ACKED, DONE, FAILED, MOTION_END, NACKED, QUEUED, SENT, Command
from .errors import AgvError, CommandError, HandshakeError, KeyMismatchError, VersionError
from .stats import LinkStats
from .telemetry import Telemetry

NEW, HANDSHAKE, READY, DEAD = "new", "handshake", "ready", "dead"
_NO_SESSION = enum_value("error", "NO_SESSION")
_OLD_SESSION = enum_value("error", "OLD_SESSION")
_UNSIGNED = enum_value("error", "UNSIGNED")
_BOOT = enum_value("event", "BOOT")

# While the robot moves, a host frame (keep-alive PING, or the resend of the command in
# flight) every 40 ms. The firmware's link watchdog (WATCHDOG_MS, default 250 ms in
# protocol/messages.yaml) stops the wheels after 250 ms without a valid frame, so a false
# trip needs about 5 frames in a row lost: on a faulted radio (5 % loss,
# +50 ms jitter) that is ~3e-6 trips per second of motion (a trip needs a
# gap (k+1)*40 ms + jitter difference >= 250 ms). 25 frames/s of 7 (PING) to 11 (DRIVE)
# bytes = 175..275 B/s per moving AGV toward it, 4 AGVs 12..19 % of a 57600 baud line;
# their ACKs (9 B) add 225 B/s per AGV on the way back (protocol/SPEC.md, section 3).
# The watchdog then stops a robot whose link died <= 250 ms after the last frame it got,
# and the servo brakes 200 mm/s to "stopped" (execute/result.py) in 0.32 s: < 0.6 s.
KEEPALIVE_MOVING_S = 0.04
KEEPALIVE_IDLE_S = 0.5
# Periods are compared with this slack so that a period that is a whole number of ticks
# (40 ms at a 10 ms tick) is not stretched by one tick by floating-point rounding.
_TICK_SLACK_S = 1e-6


@dataclass(frozen=True)
class Event:
    """An EVENT from the AGV (motion ends, bumps, battery low, watchdog stop, boot...)."""

    name: str
    code: int
    ref_seq: int
    detail: int
    received_at: float

    def as_dict(self) -> dict[str, Any]:
        return {"event": self.name, "code": self.code, "ref_seq": self.ref_seq,
                "detail": self.detail, "received_at": self.received_at}


class AgvClient:
    """Protocol client of one AGV over any Transport. See the module doc for the rules."""

    def __init__(self, transport: Transport, name: str | None = None, *,
                 handshake_timeout: float = 3.0, hello_interval: float = 0.25,
                 initial_ack_timeout: float = 0.25, min_ack_timeout: float = 0.12,
                 max_ack_timeout: float = 0.4, command_timeout: float = 4.0,
                 max_attempts: int = 100, keepalive_moving: float = KEEPALIVE_MOVING_S,
                 keepalive_idle: float = KEEPALIVE_IDLE_S, event_grace: float = 0.8,
                 link_timeout: float = 2.0, drive_expiry: float = 0.25,
                 host_version: tuple[int, int] = PROTOCOL_VERSION,
                 nonce: Callable[[], int] | None = None, key: bytes | None = None) -> None:
        """`nonce` draws the HELLO nonce of each session (default: the OS's random source;
        the simulator passes a seeded one, so that the same seed gives the same run).
        `key`: the robot's 32-byte signing key (None: an unsigned link)."""
        self.transport = transport
        self.uri: str = getattr(transport, "uri", "?")
        self.name = name or self.uri
        self.handshake_timeout = handshake_timeout
        self.hello_interval = hello_interval
        self.initial_ack_timeout = initial_ack_timeout
        self.min_ack_timeout = min_ack_timeout
        self.max_ack_timeout = max_ack_timeout
        self.command_timeout = command_timeout
        self.max_attempts = max_attempts
        self.keepalive_moving = keepalive_moving
        self.keepalive_idle = keepalive_idle
        self.event_grace = event_grace
        self.link_timeout = link_timeout
        self.host_version = host_version
        self.drive_expiry = drive_expiry
        self._nonce = nonce or (lambda: secrets.randbits(32))
        self.signer = LinkSigner(key, default_codec()) if key is not None else None
        self.session = 0                 # the session id of the last INFO; 0 = none yet
        self.sessions_opened = 0

        self.state = NEW
        self.error: AgvError | LinkError | None = None
        self.info: dict[str, Any] | None = None
        self.peer_version: tuple[int, int] | None = None
        self.telemetry: Telemetry | None = None
        self.events: deque[Event] = deque(maxlen=1000)
        self.logs: deque[tuple[float, int, str]] = deque(maxlen=200)
        self.params: dict[str, int] = {}
        self.warnings: list[str] = []
        self.stats = LinkStats()
        self.now = 0.0

        self._decoder = StreamDecoder()
        self._seq = 0
        self._queue: deque[Command] = deque()
        self._inflight: Command | None = None
        self._active: list[Command] = []        # acked motions waiting for their end
        self._awaiting_param: list[Command] = []  # acked GET_PARAMs waiting for PARAM
        self._pings: OrderedDict[int, float] = OrderedDict()  # keep-alive seq -> sent at
        self._driving = False
        self._drive_fields: dict[str, int] | None = None  # the DRIVE the keep-alive repeats
        self._hello_nonce = 0
        self._last_tx = -math.inf
        self._wait_from = 0.0          # start of the current ACK-timeout window of _inflight
        self._last_rx: float | None = None
        self._hello_started = 0.0
        self._hello_last = -math.inf
        self._hellos = 0
        self._srtt: float | None = None
        self._rttvar = 0.0

    # ------------------------------------------------------------------ status
    @property
    def connected(self) -> bool:
        """Handshake done: INFO received, versions compatible, a session open."""
        return self.state == READY

    @property
    def dead(self) -> bool:
        return self.state == DEAD

    @property
    def link_up(self) -> bool:
        """A valid frame arrived within `link_timeout` seconds."""
        return self._last_rx is not None and self.now - self._last_rx <= self.link_timeout

    @property
    def ack_timeout(self) -> float:
        """Current ACK timeout: smoothed RTT + 4 deviations, clamped (RFC 6298 style)."""
        if self._srtt is None:
            return self.initial_ack_timeout
        return min(self.max_ack_timeout,
                   max(self.min_ack_timeout, self._srtt + 4 * self._rttvar))

    @property
    def busy(self) -> bool:
        """Commands are queued, in flight or running."""
        return bool(self._queue or self._inflight or self._active or self._awaiting_param)

    @property
    def motion_active(self) -> bool:
        """The robot moves, or may: a motion acked and not ended, a non-zero DRIVE, moving
        telemetry, or a motion command in flight (the firmware starts it, and starts
        watching the link, when the first copy arrives, a round trip before its ACK)."""
        t = self.telemetry
        inflight = self._inflight
        return (bool(self._active) or self._driving or (t is not None and t.moving)
                or (inflight is not None and inflight.name in MOTION_END))

    def check(self) -> None:
        """Raise the error that killed this client, if any."""
        if self.error is not None:
            raise self.error

    def pop_events(self) -> list[Event]:
        out = list(self.events)
        self.events.clear()
        return out

    # ---------------------------------------------------------------- commands
    def drive(self, left_mm_s: float, right_mm_s: float) -> Command:
        """Open-loop wheel speeds (mm/s). The keep-alive repeats it before it expires on the
        robot; STOP, the watchdog or a missed renewal ends it."""
        return self._command("DRIVE", left_mm_s=round(left_mm_s), right_mm_s=round(right_mm_s),
                             expiry_ms=round(self.drive_expiry * 1000))

    def stop(self) -> Command:
        """Stop any motion at once (and clear FAULT).

        STOP is sent before anything else, and motion commands not yet acknowledged are
        cancelled: one still being retried might otherwise arrive after the STOP and start
        the robot again. (If it had already run, this STOP ends it.)"""
        cmd = self._command("STOP", _urgent=True)
        moving_kinds = (*MOTION_END, "DRIVE")
        pending = self._inflight
        if pending is not None and pending.name in moving_kinds and not pending.finished:
            self._inflight = None
            self._finish(pending, FAILED, error="cancelled by STOP before it was acknowledged",
                         _cancelled=True)
        for queued in [q for q in self._queue if q.name in moving_kinds]:
            self._queue.remove(queued)
            self._finish(queued, FAILED, error="cancelled by STOP before it was sent",
                         _cancelled=True)
        return cmd

    def move(self, distance_mm: float, speed_mm_s: float = 100, accel_mm_s2: float = 0) -> Command:
        """Closed-loop straight move on the robot's odometry; negative = backwards."""
        return self._command("MOVE", distance_mm=round(distance_mm),
                             speed_mm_s=round(abs(speed_mm_s)), accel_mm_s2=round(accel_mm_s2))

    def turn(self, angle_rad: float, speed_mm_s: float = 100, accel_mm_s2: float = 0) -> Command:
        """Closed-loop turn in place; positive = counter-clockwise (radians)."""
        return self._command("TURN", angle_mrad=round(angle_rad * 1000),
                             speed_mm_s=round(abs(speed_mm_s)), accel_mm_s2=round(accel_mm_s2))

    def dock(self, speed_mm_s: float = 0, max_distance_mm: float = 0,
             timeout_s: float = 0) -> Command:
        """Line-following dock from the approach pose (0 = the firmware's parameter)."""
        return self._command("DOCK", speed_mm_s=round(speed_mm_s),
                             max_distance_mm=round(max_distance_mm),
                             timeout_ms=round(timeout_s * 1000))

    def undock(self, distance_mm: float = 0, speed_mm_s: float = 0) -> Command:
        return self._command("UNDOCK", distance_mm=round(distance_mm), speed_mm_s=round(speed_mm_s))

    def set_param(self, name: str, value: int) -> Command:
        spec = _param_spec(name)
        if not spec.min <= int(value) <= spec.max:
            raise ValueError(f"parameter {spec.name} = {value} is outside {spec.min}..{spec.max}")
        return self._command("SET_PARAM", param=spec.param_id, value=int(value))

    def get_param(self, name: str) -> Command:
        return self._command("GET_PARAM", param=_param_spec(name).param_id)

    def set_pose(self, x_mm: float, y_mm: float, heading_rad: float) -> Command:
        wrapped = (heading_rad + math.pi) % (2 * math.pi) - math.pi
        return self._command("SET_POSE", x_mm=round(x_mm), y_mm=round(y_mm),
                             heading_mrad=round(wrapped * 1000))

    def _command(self, name: str, _urgent: bool = False, **fields: Any) -> Command:
        if self.state == DEAD:
            raise CommandError(f"{name} to {self.uri}: link is down: {self.error}")
        try:
            encode_frame(name, 0, **fields)   # validates ranges now, with a clear message
        except ProtocolError as exc:
            raise ValueError(f"{name} to {self.uri}: {exc}") from None
        cmd = Command(name, fields, msg_id=MESSAGE_IDS[name], created_at=self.now, uri=self.uri)
        if name == "DRIVE":
            self._driving = bool(fields["left_mm_s"] or fields["right_mm_s"])
            self._drive_fields = dict(fields) if self._driving else None
        elif name == "STOP":
            self._driving = False
            self._drive_fields = None
        if _urgent:
            self._queue.appendleft(cmd)
        else:
            self._queue.append(cmd)
        return cmd

    # -------------------------------------------------------------------- step
    def step(self, now: float) -> None:
        """Do everything due at host time `now`. Never raises for link trouble: a fatal
        problem (version mismatch, handshake timeout, port gone) sets `error` and `dead`."""
        self.now = now
        if self.stats.started_at is None:
            self.stats.started_at = now
        if self.state == DEAD:
            return
        try:
            data = self.transport.read()
            if data:
                self.stats.bytes_in += len(data)
                for item in self._decoder.feed(data):
                    if isinstance(item, Message):
                        self._on_message(item)
                    else:
                        self._on_decode_error(item)
                    if self.state == DEAD:
                        return
            if self.state == NEW:
                self.state = HANDSHAKE
                self._hello_started = now
            if self.state == HANDSHAKE:
                self._service_handshake(now)
            if self.state == READY:
                self._service_inflight(now)
                self._service_waiting(now)
                self._send_next(now)
                self._keepalive(now)
        except LinkError as exc:
            self._die(exc)

    def close(self) -> None:
        try:
            self.transport.close()
        except LinkError:
            pass
        if self.state != DEAD:
            self.state = DEAD

    # --------------------------------------------------------------- internals
    def _next_seq(self) -> int:
        self._seq = self._seq % 255 + 1   # 1..255: ref_seq 0 means "no command"
        return self._seq

    def _send(self, name: str, seq: int, **fields: Any) -> None:
        # Every frame is signed, HELLO too. A robot that rebooted may be ahead of this
        # host's clock: it NACKs the HELLO as replayed, the NACK's timestamp moves the
        # signer past the robot's clock, and the next HELLO repeat is taken.
        if self.signer is not None:
            frame = self.signer.encode(name, seq, self.session, **fields)
        else:
            frame = encode_frame(name, seq, trailer=Trailer(self.session), **fields)
        self.transport.write(frame)
        self.stats.frames_out += 1
        self.stats.bytes_out += len(frame)
        self._last_tx = self.now

    def _die(self, exc: AgvError | LinkError) -> None:
        self.error = exc
        self.state = DEAD
        for cmd in [self._inflight, *self._queue, *self._active, *self._awaiting_param]:
            if cmd is not None and not cmd.finished:
                self._finish(cmd, FAILED, error=f"link failed: {exc}")
        self._inflight = None
        self._queue.clear()
        self._active.clear()
        self._awaiting_param.clear()

    def _finish(self, cmd: Command, status: str, _cancelled: bool = False, **attrs: Any) -> None:
        cmd.status = status
        cmd.finished_at = self.now
        for k, v in attrs.items():
            setattr(cmd, k, v)
        if status == FAILED and not _cancelled:
            self.stats.failures += 1

    def _update_rtt(self, rtt: float) -> None:
        self.stats.add_rtt(rtt)
        if self._srtt is None:
            self._srtt, self._rttvar = rtt, rtt / 2
        else:
            self._rttvar = 0.75 * self._rttvar + 0.25 * abs(self._srtt - rtt)
            self._srtt = 0.875 * self._srtt + 0.125 * rtt

    # handshake ---------------------------------------------------------------
    def _service_handshake(self, now: float) -> None:
        if now - self._hello_started >= self.handshake_timeout:
            self._die(self._handshake_failure())
            return
        if now - self._hello_last >= self.hello_interval:
            if self._hellos == 0:
                self._hello_nonce = self._nonce() & 0xFFFFFFFF
            # Repeats keep the nonce: the firmware answers them with the same session.
            self._send("HELLO", self._next_seq(), host_major=self.host_version[0],
                       host_minor=self.host_version[1], host_nonce=self._hello_nonce)
            self._hello_last = now
            self._hellos += 1

    def _handshake_failure(self) -> AgvError:
        if self.peer_version is not None:
            return self._version_error(self.peer_version)
        s = self.stats
        remote = getattr(self.transport, "remote", None)
        if s.bytes_in == 0 and remote is not None:
            why = f"nothing answers on {remote[0]}:{remote[1]}"
            if getattr(self.transport, "own_datagrams", 0):
                why += (" (that is this host's own listening port: the link heard only its own "
                        "frames; a robot on this host needs ?local=ANOTHER_PORT)")
            elif getattr(self.transport, "refused", 0):
                why += f" (the host refused {self.transport.refused} datagrams: no program listens on that port)"
            else:
                why += ": check that the robot is powered, its radio, and the address and port"
        elif s.bytes_in == 0:
            why = ("nothing at all came back: check that the robot is powered, the cable or "
                   "radio, and the port")
        elif s.frames_in == 0 and s.bad_signature > 0:
            return KeyMismatchError(
                f"{self.uri}: the robot answers, but none of its {s.bad_signature} frames "
                f"verifies under this host's key: the key file is not this robot's")
        elif s.frames_in == 0:
            why = (f"{s.bytes_in} bytes came back but no valid frame "
                   f"({s.crc_errors} CRC, {s.decode_errors} other errors): wrong baud rate, "
                   f"or not pipeless firmware on the other end?")
        else:
            why = f"{s.frames_in} frames came back but no INFO"
        foreign = getattr(self.transport, "dropped_datagrams", 0)
        if foreign:
            why += (f"; {foreign} datagrams from other addresses were dropped (last from "
                    f"{getattr(self.transport, 'last_foreign_source', '?')}): is the robot's "
                    f"address in the URI right?")
        return HandshakeError(f"{self.uri}: no answer to HELLO within "
                              f"{self.handshake_timeout:g} s ({self._hellos} sent); {why}")

    def _version_error(self, peer: tuple[int, int]) -> VersionError:
        host = self.host_version
        return VersionError(
            f"{self.uri}: protocol version mismatch: the AGV firmware speaks {peer[0]}.{peer[1]}, "
            f"this host speaks {host[0]}.{host[1]}. Reflash the robot with this checkout's "
            f"firmware: `make flash PORT={_flash_port(self.uri)}` (or use a pipeless host of "
            f"protocol {peer[0]}.x).", peer=peer, host=host)

    def _on_info(self, fields: dict[str, Any], version: tuple[int, int]) -> None:
        peer = (fields.get("proto_major", version[0]), fields.get("proto_minor", version[1]))
        self.peer_version = peer
        if self.state != HANDSHAKE:
            self.info = dict(fields)   # a late duplicate INFO: just refresh
            return
        if peer[0] != self.host_version[0]:
            self._die(self._version_error(peer))
            return
        keyed = bool(fields.get("keyed", 0))
        if keyed != (self.signer is not None):
            self._die(KeyMismatchError(
                f"{self.uri}: the robot has a signing key but this host none: name its key file "
                f"in the plant file (agvs: key_file: PATH) or pass --key-file" if keyed else
                f"{self.uri}: this host signs with a key, but the robot has none (or another "
                f"record): {self._how_to_key_the_robot()}"))
            return
        if peer[1] != self.host_version[1]:
            self.warnings.append(
                f"{self.uri}: firmware protocol {peer[0]}.{peer[1]}, host {self.host_version[0]}."
                f"{self.host_version[1]}: compatible; fields new to one side read as zero")
        session = int(fields.get("session_id", 0))
        if session == 0:
            return   # the firmware opened no session (e.g. it refused this HELLO): retry
        if self._hellos == 1:    # unambiguous: the INFO answers the only HELLO sent
            self._update_rtt(self.now - self._hello_last)
        self.info = dict(fields)
        self.session = session
        self.sessions_opened += 1
        self.state = READY

    def _how_to_key_the_robot(self) -> str:
        if self.uri.startswith("sim://"):   # its emulated EEPROM is filled from the plant file
            return ("a simulated robot takes its key from the plant file (agvs: key_file: PATH, with "
                    "--plant); --key-file is the host's key only")
        return "write it with `pipeless agv key --key-file FILE --robot-id N --port PORT`"

    def _reopen(self, why: str) -> None:
        """The firmware lost our session (it restarted): open a new one. Motions it was
        running are gone; commands not yet acknowledged are sent again in the new one."""
        self.warnings.append(f"{self.uri}: {why}; opening a new session")
        for cmd in list(self._active):
            self._active.remove(cmd)
            self._finish(cmd, FAILED, error=f"the AGV lost the session during the motion ({why})")
        if self._inflight is not None:
            cmd, self._inflight = self._inflight, None
            cmd.status = QUEUED
            self._queue.appendleft(cmd)
        self._driving = False
        self._drive_fields = None
        self.session = 0
        self.state = HANDSHAKE
        self._hello_started = self.now
        self._hello_last = -math.inf
        self._hellos = 0

    # receive -----------------------------------------------------------------
    def _on_decode_error(self, err: ProtocolError) -> None:
        if isinstance(err, VersionMismatch):
            self.stats.version_errors += 1
            self.peer_version = (err.peer_major, err.peer_minor)
            if err.info is not None and self.state == HANDSHAKE:
                self._on_info(err.info, self.peer_version)
        elif err.code == "crc":
            self.stats.crc_errors += 1
        else:
            self.stats.decode_errors += 1

    def _on_message(self, msg: Message) -> None:
        f = msg.fields
        name = msg.name
        if self.signer is not None and self.signer.check(msg) is not None:
            if name == "INFO" and self.state == HANDSHAKE and not f.get("keyed", 0):
                self._die(KeyMismatchError(
                    f"{self.uri}: this host signs with a key, but the robot has none: "
                    f"{self._how_to_key_the_robot()}"))
                return
            self.stats.bad_signature += 1   # not from the robot holding the key: ignored
            return
        if not self._session_ok(msg):
            self.stats.foreign_session += 1
            return
        self.stats.frames_in += 1
        self._last_rx = self.now
        if name == "TELEMETRY":
            self._on_telemetry(msg)
        elif name in ("ACK", "NACK"):
            self._on_ack(f["ack_seq"], f["ack_id"], None if name == "ACK" else f["error"])
        elif name == "EVENT":
            self._on_event(f["code"], f["ref_seq"], f["detail"])
        elif name == "PARAM":
            self._on_param(f["param"], f["value"])
        elif name == "INFO":
            self._on_info(f, msg.version)
        elif name == "LOG":
            self.logs.append((self.now, f.get("level", 0), f.get("text", "")))

    def _session_ok(self, msg: Message) -> bool:
        """Frames of our session; besides those only what a session starts from: the INFO
        answering our HELLO, and (session 0) the firmware's BOOT event and the frames it
        sends before any HELLO."""
        if msg.session == self.session and self.session != 0:
            return True
        if msg.name == "INFO":
            return self.state == HANDSHAKE
        return msg.session == 0 and (self.state == HANDSHAKE or (
            msg.name == "EVENT" and msg.fields.get("code") == _BOOT))

    def _on_telemetry(self, msg: Message) -> None:
        self.stats.telemetry += 1
        state = enum_name("fw_state", msg.fields.get("fw_state", 0), "?")
        self.telemetry = Telemetry(dict(msg.fields), self.now, msg.seq, state)
        for cmd in list(self._active):
            running_state = MOTION_END[cmd.name][1]
            if state == running_state:
                cmd._idle_since = None
            elif cmd._idle_since is None:
                cmd._idle_since = self.now

    def _on_ack(self, seq: int, msg_id: int, error: int | None) -> None:
        if error == _UNSIGNED and self.signer is None:
            self._die(KeyMismatchError(
                f"{self.uri}: the robot has a signing key and refuses unsigned frames (NACK "
                f"UNSIGNED): name its key file in the plant file (agvs: key_file: PATH) or "
                f"pass --key-file"))
            return
        if error == _NO_SESSION:
            if self.state == READY:
                self._reopen("the AGV has no session (it restarted?)")
            return
        if error == _OLD_SESSION:
            self._die(AgvError(
                f"{self.uri}: another host opened a session with this robot, which now refuses "
                f"this one's frames (NACK OLD_SESSION): is a second pipeless talking to it?"))
            return
        cmd = self._inflight
        if cmd is not None and cmd.seq == seq and cmd.msg_id == msg_id:
            self._inflight = None
            wait = self.now - cmd.first_sent_at
            if self.stats.ack_wait_max is None or wait > self.stats.ack_wait_max:
                self.stats.ack_wait_max = wait
            if cmd.attempts == 1:
                cmd.rtt = wait
                self._update_rtt(cmd.rtt)
            if error is not None:
                self.stats.nacks += 1
                self._finish(cmd, NACKED, error=enum_name("error", error, f"error {error}"))
                return
            cmd.acked_at = self.now
            if cmd.status == DONE:       # its motion EVENT overtook the lost ACK
                return
            cmd.status = ACKED
            if cmd.is_motion:
                self._active.append(cmd)
            elif cmd.wants_param and cmd.value is None:
                self._awaiting_param.append(cmd)
            else:
                self._finish(cmd, DONE)
            return
        if seq in self._pings:     # a keep-alive (PING, or the DRIVE repeated)
            self._update_rtt(self.now - self._pings.pop(seq))
            return
        self.stats.late_acks += 1   # a re-ACK of a retry already answered, or given up

    def _on_event(self, code: int, ref_seq: int, detail: int) -> None:
        self.stats.events += 1
        name = enum_name("event", code, f"EVENT_{code}")
        self.events.append(Event(name, code, ref_seq, detail, self.now))
        if name == "BOOT":
            # The firmware restarted: whatever it was doing is gone, and so is our session.
            for cmd in list(self._active):
                self._active.remove(cmd)
                self._finish(cmd, FAILED, error="the AGV rebooted during the motion")
            if self.state == READY:
                self._reopen("the AGV restarted (EVENT BOOT)")
            return
        if not ref_seq:
            return
        for cmd in [*self._active, self._inflight]:
            if cmd is not None and cmd.is_motion and cmd.seq == ref_seq:
                if cmd in self._active:
                    self._active.remove(cmd)
                # If still in flight (ACK lost) it stays in flight until the re-ACK, so
                # nothing else is sent that could make the firmware forget this seq.
                self._finish(cmd, DONE, event=name, detail=detail)
                if name == "DOCK_FAILED":
                    cmd.error = enum_name("dock_fail", detail, f"reason {detail}")
                return

    def _on_param(self, param_id: int, value: int) -> None:
        pname = enum_name("param", param_id, f"PARAM_{param_id}")
        self.params[pname] = value
        for cmd in [self._inflight, *self._awaiting_param]:
            if cmd is not None and cmd.name in ("GET_PARAM", "SET_PARAM") \
                    and cmd.fields["param"] == param_id and cmd.value is None:
                cmd.value = value
                if cmd in self._awaiting_param:
                    self._awaiting_param.remove(cmd)
                    self._finish(cmd, DONE)
                # in flight: finished on its ACK (or the ACK's retry)
                return

    # send / timers -------------------------------------------------------------
    def _send_next(self, now: float) -> None:
        if self._inflight is not None or not self._queue:
            return
        cmd = self._queue.popleft()
        cmd.seq = self._next_seq()
        cmd.status = SENT
        cmd.first_sent_at = now
        self._wait_from = now
        self._transmit(cmd, now)
        self.stats.commands += 1
        self._inflight = cmd

    def _transmit(self, cmd: Command, now: float) -> None:
        self._send(cmd.name, cmd.seq, **cmd.fields)
        cmd.attempts += 1
        cmd.last_sent_at = now

    def _service_inflight(self, now: float) -> None:
        cmd = self._inflight
        if cmd is None:
            return
        since = now - cmd.last_sent_at
        timeout = self.ack_timeout
        # While the robot moves, the resends are also the watchdog keep-alive.
        interval = min(timeout, self.keepalive_moving) if self.motion_active else timeout
        if since < interval - _TICK_SLACK_S:
            return
        # An ACK timeout is a whole `timeout` of waiting, whatever the keep-alive resends
        # in between (they restart `since`, not the wait).
        if now - self._wait_from >= timeout - _TICK_SLACK_S:
            self.stats.ack_timeouts += 1
            self._wait_from = now
        if cmd.attempts >= self.max_attempts or now - cmd.first_sent_at >= self.command_timeout:
            self._inflight = None
            if cmd.status == DONE:    # its end EVENT came, only the (re-)ACK never did
                return
            self._finish(cmd, FAILED, error=(
                f"no ACK after {cmd.attempts} attempts in {now - cmd.first_sent_at:.2f} s "
                f"(link lost or robot off?)"))
            return
        self.stats.retries += 1
        self._transmit(cmd, now)

    def _service_waiting(self, now: float) -> None:
        for cmd in list(self._active):
            if cmd._idle_since is not None and now - cmd._idle_since >= self.event_grace:
                self._active.remove(cmd)
                self.stats.events_inferred += 1
                t = self.telemetry
                ok_state = {"DOCK": "DOCKED"}.get(cmd.name, "IDLE")
                if t is not None and t.state == ok_state:
                    self._finish(cmd, DONE, inferred=True)
                else:
                    self._finish(cmd, DONE, inferred=True,
                                 event=f"ENDED_IN_{t.state if t else 'UNKNOWN'}")
        for cmd in list(self._awaiting_param):
            if now - cmd.acked_at >= 3 * self.ack_timeout:
                # The PARAM answer was lost; asking again is harmless (a read), but needs a
                # new seq, or the firmware would only re-ACK.
                self._awaiting_param.remove(cmd)
                cmd.status = QUEUED
                self._queue.appendleft(cmd)
        stale = [s for s, t in self._pings.items() if now - t > 2.0]
        for s in stale:
            del self._pings[s]
            self.stats.ping_timeouts += 1

    def _keepalive(self, now: float) -> None:
        if self._inflight is not None or self._queue:
            return
        period = self.keepalive_moving if self.motion_active else self.keepalive_idle
        if now - self._last_tx >= period - _TICK_SLACK_S:
            seq = self._next_seq()
            if self._drive_fields is not None:
                self._send("DRIVE", seq, **self._drive_fields)   # renews its expiry
            else:
                self._send("PING", seq)
            self._pings[seq] = now
            while len(self._pings) > 64:
                self._pings.popitem(last=False)
                self.stats.ping_timeouts += 1


def _param_spec(name: str):
    key = str(name).strip().upper()
    if key not in PARAMS:
        raise ValueError(f"unknown parameter {name!r}; known: {', '.join(sorted(PARAMS))}")
    return PARAMS[key]


def _flash_port(uri: str) -> str:
    if uri.startswith("serial://") and "://" not in uri[len("serial://"):]:
        return uri[len("serial://"):].split("?", 1)[0]
    return "/dev/ttyACM0"
