"""The Create's Open Interface as a byte-level device (Create 1 OI v2 and Create 2).

Bytes in (from the firmware's UART) are parsed exactly like the robot does: an opcode
then its data bytes; an incomplete command waits for the rest; unknown bytes are
ignored. Replies are the bare data bytes of the requested packets, big-endian.

Modes: Off (only Start answers) -> 128 Passive -> 131 Safe / 132 Full. In Passive, actuator
commands are ignored. In Safe, a cliff while driving forward, a wheel drop or charger
power stops the motors and drops the OI to Passive. Full turns those reflexes off.

Odometry: packet 19/20 report the distance (mm) / angle (deg) since they were last read,
truncated toward zero (the fraction is lost) and saturated to 16 bits. Create 2 adds the
cumulative encoder counts 43/44, wrapping at 16 bits.
"""

from __future__ import annotations

import random
import struct

from .body import Body

OFF, PASSIVE, SAFE, FULL = 0, 1, 2, 3

# Packet id -> (size, signed). Ids 15-16 / 32-33 differ per model only in meaning.
_SINGLE: dict[int, tuple[int, bool]] = {}
for _i in range(7, 19):
    _SINGLE[_i] = (1, False)
_SINGLE.update({19: (2, True), 20: (2, True), 21: (1, False), 22: (2, False), 23: (2, True),
                24: (1, True), 25: (2, False), 26: (2, False)})
for _i in range(27, 32):
    _SINGLE[_i] = (2, False)
_SINGLE.update({32: (1, False), 33: (2, False), 34: (1, False), 35: (1, False), 36: (1, False),
                37: (1, False), 38: (1, False), 39: (2, True), 40: (2, True), 41: (2, True),
                42: (2, True)})
_CREATE2_SINGLE = {43: (2, False), 44: (2, False), 45: (1, False)}
for _i in range(46, 52):
    _CREATE2_SINGLE[_i] = (2, False)
_CREATE2_SINGLE.update({52: (1, False), 53: (1, False), 54: (2, True), 55: (2, True),
                        56: (2, True), 57: (2, True), 58: (1, False)})

GROUPS_1 = {0: range(7, 27), 1: range(7, 17), 2: range(17, 21), 3: range(21, 27),
            4: range(27, 35), 5: range(35, 43), 6: range(7, 43)}
GROUPS_2 = dict(GROUPS_1)
GROUPS_2.update({100: range(7, 59), 101: range(43, 59), 106: range(46, 52), 107: range(54, 59)})

# Opcode -> number of data bytes; None = variable (decided by the first data byte).
_OPCODES_1: dict[int, int | None] = {
    128: 0, 129: 1, 130: 0, 131: 0, 132: 0, 134: 0, 135: 0, 136: 1, 137: 4, 138: 1, 139: 3,
    140: None, 141: 1, 142: 1, 143: 0, 144: 3, 145: 4, 147: 1, 148: None, 149: None, 150: 1,
    151: 1, 152: None, 153: 0, 154: 0, 155: 1, 156: 2, 157: 2, 158: 1,
}
_OPCODES_2: dict[int, int | None] = {
    k: v for k, v in _OPCODES_1.items() if k not in (136, 147, 151, 152, 153, 154, 155, 156, 157, 158)
}
_OPCODES_2.update({7: 0, 133: 0, 146: 4, 162: 2, 163: 4, 164: 4, 165: 1, 167: 15, 168: 3, 173: 0})

BAUD_CODES = [300, 600, 1200, 2400, 4800, 9600, 14400, 19200, 28800, 38400, 57600, 115200]


def packet_size(model: int, packet_id: int) -> int | None:
    """Bytes the robot sends for a packet id (group or single), None if it has no such id."""
    groups = GROUPS_2 if model == 2 else GROUPS_1
    if packet_id in groups:
        return sum(packet_size(model, i) for i in groups[packet_id])
    single = _SINGLE.get(packet_id) or (_CREATE2_SINGLE.get(packet_id) if model == 2 else None)
    return single[0] if single else None


def _s16(v: float) -> int:
    return max(-32768, min(32767, int(v)))


class OIDevice:
    def __init__(self, body: Body, rng: random.Random, line_baud: int) -> None:
        self.body = body
        self.model = body.p.model
        self.rng = rng
        self.mode = OFF
        self.baud = 115200 if self.model == 2 else 57600
        self.line_baud = line_baud
        self._opcodes = _OPCODES_2 if self.model == 2 else _OPCODES_1
        self._groups = GROUPS_2 if self.model == 2 else GROUPS_1
        self._buf = bytearray()
        self.out = bytearray()   # reply bytes produced, collected by the plant
        self.req_velocity = 0
        self.req_radius = 0
        self.req_right = 0
        self.req_left = 0
        self.stream_ids: list[int] = []
        self.stream_on = False
        self.song_number = 0
        self.ignored_bytes = 0
        self.commands = 0

    # -- bytes -------------------------------------------------------------------------
    def feed(self, data: bytes) -> None:
        """Bytes from the firmware's OI UART."""
        if self.baud != self.line_baud:
            # Different baud rates at both ends: the robot sees framing errors only.
            self.ignored_bytes += len(data)
            return
        self._buf += data
        while self._buf:
            op = self._buf[0]
            need = self._opcodes.get(op, -1)
            if need == -1 or (self.mode == OFF and op not in (128, 7)):
                del self._buf[0]
                self.ignored_bytes += 1
                continue
            if need is None:
                if op == 140:  # [140][song][length][note, duration] * length
                    if len(self._buf) < 3:
                        return
                    need = 2 + 2 * self._buf[2]
                else:          # [op][n][n bytes]
                    if len(self._buf) < 2:
                        return
                    need = 1 + self._buf[1]
            if len(self._buf) < 1 + need:
                return
            args = bytes(self._buf[1:1 + need])
            del self._buf[:1 + need]
            self.commands += 1
            self._execute(op, args)

    # -- commands ----------------------------------------------------------------------
    def _execute(self, op: int, a: bytes) -> None:
        if op == 128:
            self.mode = PASSIVE
            self._stop_motors()
        elif op == 7:
            self.reset()
        elif op == 173:  # Create 2 Stop: OI off
            self._stop_motors()
            self.mode = OFF
        elif op == 133:  # Create 2 Power: down to Passive
            self._stop_motors()
            self.mode = PASSIVE
        elif op == 129:
            if a[0] < len(BAUD_CODES):
                self.baud = BAUD_CODES[a[0]]
        elif op in (130, 131):
            self.mode = SAFE
            self._stop_motors()
        elif op == 132:
            self.mode = FULL
        elif op in (134, 135, 136, 143):  # demos/cleaning: the robot takes over (Passive)
            self._stop_motors()
            self.mode = PASSIVE
        elif op == 137:
            if self.mode in (SAFE, FULL):
                v, r = struct.unpack(">hh", a)
                self._drive(v, r)
        elif op == 145:
            if self.mode in (SAFE, FULL):
                right, left = struct.unpack(">hh", a)
                right = max(-500, min(500, right))
                left = max(-500, min(500, left))
                self.req_right, self.req_left = right, left
                self.req_velocity, self.req_radius = (right + left) // 2, 0
                self.body.set_wheels(left, right)
        elif op == 146:
            if self.mode in (SAFE, FULL):
                right, left = struct.unpack(">hh", a)
                self.body.set_wheels(max(-255, min(255, left)) * 500 / 255,
                                     max(-255, min(255, right)) * 500 / 255)
        elif op == 142:
            self._reply([a[0]])
        elif op == 149:
            self._reply(list(a[1:]))
        elif op == 148:
            self.stream_ids = list(a[1:])
            self.stream_on = True
        elif op == 150:
            self.stream_on = bool(a[0])
        elif op == 140:
            pass
        elif op == 141:
            self.song_number = a[0] & 0x0F
        elif op == 154:
            self.out += b"\x00"  # empty script
        # everything else (LEDs, drivers, songs, schedule...) is accepted and ignored

    def _drive(self, v: int, r: int) -> None:
        v = max(-500, min(500, v))
        self.req_velocity, self.req_radius = v, r
        b = self.body.p.wheelbase_mm
        if r in (-32768, 32767):
            left = right = float(v)
        elif r == -1:   # spin clockwise
            left, right = float(v), float(-v)
        elif r == 1:    # spin counter-clockwise
            left, right = float(-v), float(v)
        else:
            r = max(-2000, min(2000, r))
            if r == 0:
                left = right = float(v)
            else:
                right = v * (r + b / 2) / r
                left = v * (r - b / 2) / r
                m = max(abs(left), abs(right))
                if m > 500:
                    left, right = left * 500 / m, right * 500 / m
        self.req_right, self.req_left = int(right), int(left)
        self.body.set_wheels(left, right)

    def _stop_motors(self) -> None:
        self.req_velocity = self.req_right = self.req_left = 0
        self.body.set_wheels(0.0, 0.0)

    def reset(self) -> None:
        """Opcode 7 (Create 2) / power cycle: OI off, motors stopped, banner queued."""
        self._stop_motors()
        self.mode = OFF
        self.stream_on = False
        self._buf.clear()
        self.out += self.body.p.boot_text

    # -- reflexes (called after every 15 ms sensor tick) --------------------------------
    def on_sensor_tick(self) -> None:
        if self.mode == SAFE:
            b = self.body
            forward = b.cmd_l > 0 or b.cmd_r > 0
            cliff = any(s < b.p.cliff_flag_below for s in b.cliff_base)
            if b.wheel_drops or b.charging_sources or (cliff and forward):
                self._stop_motors()
                self.mode = PASSIVE
        if self.stream_on and self.stream_ids:
            data = bytearray()
            for pid in self.stream_ids:
                body = self._packet(pid)
                if body is None:
                    continue
                data.append(pid)
                data += body
            frame = bytearray([19, len(data)]) + data
            frame.append((-sum(frame)) & 0xFF)
            self.out += frame

    # -- sensors -----------------------------------------------------------------------
    def _reply(self, ids: list[int]) -> None:
        for pid in ids:
            body = self._packet(pid)
            if body is not None:
                self.out += body

    def _packet(self, pid: int) -> bytes | None:
        group = self._groups.get(pid)
        if group is not None:
            return b"".join(self._single(i) for i in group)
        if pid in _SINGLE or (self.model == 2 and pid in _CREATE2_SINGLE):
            return self._single(pid)
        return None

    def _single(self, pid: int) -> bytes:
        size, signed = _SINGLE.get(pid) or _CREATE2_SINGLE[pid]
        v = self.value(pid)
        if size == 1:
            return struct.pack(">b" if signed else ">B", v)
        return struct.pack(">h" if signed else ">H", v)

    def cliff_signal(self, i: int) -> int:
        b = self.body
        noise = b.p.cliff_noise
        v = b.cliff_base[i] + (self.rng.randint(-noise, noise) if noise else 0)
        return max(0, min(4095, int(v)))

    def value(self, pid: int) -> int:
        """The integer the robot would report for a single packet id (reading 19/20 resets)."""
        b = self.body
        if pid == 7:
            return (b.bumps & 0x03) | (b.wheel_drops & (0x1C if self.model == 1 else 0x0C))
        if 9 <= pid <= 12:
            return int(b.cliff_base[pid - 9] < b.p.cliff_flag_below)
        if pid == 19:
            v = _s16(b.dist_acc)          # int() truncates toward zero: the fraction is lost
            b.dist_acc = 0.0
            return v
        if pid == 20:
            v = _s16(b.angle_acc_deg)
            b.angle_acc_deg = 0.0
            return v
        if pid == 21:
            return b.charging_state
        if pid == 22:
            return max(0, min(65535, b.voltage_mv))
        if pid == 23:
            return _s16(b.current_ma)
        if pid == 24:
            return max(-128, min(127, int(round(b.temperature_c))))
        if pid == 25:
            return max(0, min(65535, int(b.charge_mah)))
        if pid == 26:
            return max(0, min(65535, int(b.capacity_mah)))
        if 28 <= pid <= 31:
            return self.cliff_signal(pid - 28)
        if pid == 34:
            return b.charging_sources
        if pid == 35:
            return self.mode
        if pid == 36:
            return self.song_number
        if pid == 38:
            return len(self.stream_ids) if self.stream_on else 0
        if pid == 39:
            return self.req_velocity
        if pid == 40:
            return max(-32768, min(32767, self.req_radius))
        if pid == 41:
            return self.req_right
        if pid == 42:
            return self.req_left
        if pid == 43:
            return b.counts_l
        if pid == 44:
            return b.counts_r
        if pid in (54, 55):
            w = b.w_l if pid == 54 else b.w_r
            return _s16(abs(w) * b.p.motor_current_ma_per_mm_s)
        if pid == 58:
            return int(b.ground_l + b.ground_r > 0)
        return 0
