"""The physical Create: wheel servos, differential-drive kinematics, encoders, battery.

The OI device (oi_device.py) only commands wheel speeds and reads the values this body
refreshes on its 15 ms sensor tick. Kinematics integrate at a fine step (1 ms) while the
robot moves; a robot at rest costs almost nothing per step.

Odometry chain (why the encoder reading and the ground truth differ):
  commanded speed -> wheel servo (first order, accel-limited, separately up/down) -> the
  wheel turns at w (what the encoders count) -> the ground moves at
  w * wheel_scale * ground_scale * (1 - slip_k * max(0, |w| - slip_onset)^2) * (1 + OU noise)
  (and * ground_scale_reverse when the wheel turns backwards) -> pose, blocked by end
  stops and other robots (the wheels then spin: the encoders keep
  counting, the body stays).
"""

from __future__ import annotations

import math
import random

from ..model.plant import Pose
from .params import CreateParams
from .world import Floor, bumper_bits, penetration

SUBSTEP_S = 0.0025


class Body:
    def __init__(self, params: CreateParams, pose: Pose, rng: random.Random, floor: Floor) -> None:
        self.p = params
        self.floor = floor
        self.rng = rng
        self.x, self.y, self.theta = pose.x, pose.y, pose.theta
        self.heading_total = 0.0  # unwrapped heading change since start (ground truth)
        self.t = 0.0
        # Commanded (after the OI's clamp/quantisation) and actual encoder-level wheel speeds.
        self.cmd_l = 0.0
        self.cmd_r = 0.0
        self.tgt_l = 0.0   # what the servo actually settles at
        self.tgt_r = 0.0
        self.w_l = 0.0
        self.w_r = 0.0
        self.ground_l = 0.0
        self.ground_r = 0.0
        # Per-wheel scale error, fixed for this robot.
        self.scale_l = 1.0 + rng.gauss(0.0, params.wheel_scale_sigma)
        self.scale_r = 1.0 + rng.gauss(0.0, params.wheel_scale_sigma)
        self.noise_l = 0.0
        self.noise_r = 0.0
        # Encoder positions (mm of wheel travel, signed) and their last count at a tick.
        self.enc_l = 0.0
        self.enc_r = 0.0
        self._cnt_l = 0
        self._cnt_r = 0
        # What the Create's sensor tick produces: deltas since the last OI read (float,
        # the OI truncates on read), cumulative Create 2 counts, bump/cliff/battery.
        self.dist_acc = 0.0
        self.angle_acc_deg = 0.0
        self.counts_l = 0
        self.counts_r = 0
        self.bumps = 0
        self.wheel_drops = 0      # bit2 right, bit3 left, bit4 caster (packet 7 layout)
        self.cliff_base = [params.cliff_floor_signal] * 4
        self._cliff_pose: tuple[float, float, float] | None = None
        # The Create's 15 ms sensor clock runs free of the Mega's: a random phase per robot.
        self.next_tick = params.sensor_period_s * (0.05 + 0.95 * rng.random())
        # Battery.
        self.capacity_mah = params.capacity_mah
        self.charge_mah = params.capacity_mah * params.initial_pct / 100.0
        self.current_ma = -params.idle_current_ma
        self.temperature_c = 24.0
        self.charging_state = 0
        self.charging_sources = 0
        self.allow_charging = True
        self._acc_l = 0.0
        self._acc_r = 0.0
        self._others: tuple[tuple[float, float, float], ...] = ()
        self._bump_key: object = None
        self._floor_clear = (0.0, 0.0, -1.0)   # (x, y, clearance to end stops there)
        self._docked: str | None = None
        self._docked_key: object = None

    # -- world -------------------------------------------------------------------------
    @property
    def pose(self) -> Pose:
        return Pose(self.x, self.y, self.theta)

    def set_others(self, others: tuple[tuple[float, float, float], ...]) -> None:
        """Discs (x, y, r) of the other robots, refreshed by the plant every step."""
        self._others = others

    @property
    def moving(self) -> bool:
        return (self.w_l != 0.0 or self.w_r != 0.0 or self.cmd_l != 0.0 or self.cmd_r != 0.0)

    def set_wheels(self, left: float, right: float) -> None:
        """Wheel speeds from the OI (already clamped to +-500 mm/s)."""
        step = self.p.speed_step_mm_s
        if step > 0:
            left = round(left / step) * step
            right = round(right / step) * step
        self.cmd_l, self.cmd_r = float(left), float(right)
        # The wheel servo settles a little below the command (steady-state error).
        d = self.p.servo_deficit_mm_s
        self.tgt_l = math.copysign(max(0.0, abs(left) - d), left)
        self.tgt_r = math.copysign(max(0.0, abs(right) - d), right)

    # -- time --------------------------------------------------------------------------
    def advance(self, t1: float, on_tick) -> None:
        """Integrate to t1; call on_tick() after every 15 ms sensor refresh."""
        while self.next_tick <= t1:
            self._integrate(self.next_tick)
            self._sensor_tick()
            on_tick()
            self.next_tick += self.p.sensor_period_s
        self._integrate(t1)

    def _integrate(self, t1: float) -> None:
        dt_total = t1 - self.t
        if dt_total <= 0:
            return
        if not self.moving:
            self.t = t1
            self.ground_l = self.ground_r = 0.0
            return
        p = self.p
        n = max(1, int(math.ceil(dt_total / SUBSTEP_S - 1e-9)))
        h = dt_total / n
        gl_k = self.scale_l * p.ground_scale * (1.0 + self.noise_l)
        gr_k = self.scale_r * p.ground_scale * (1.0 + self.noise_r)
        if self.wheel_drops & 0x08:  # a dropped wheel spins in the air: no traction
            gl_k = 0.0
        if self.wheel_drops & 0x04:
            gr_k = 0.0
        k = min(1.0, h / p.tau_s)
        up, down = p.accel_up_mm_s2 * h, p.accel_down_mm_s2 * h
        slip_k, onset = p.slip_k, p.slip_onset_mm_s
        rev = p.ground_scale_reverse
        base = p.wheelbase_mm * p.wheelbase_ratio
        r = p.radius_mm
        cmd_l, cmd_r = self.tgt_l, self.tgt_r
        wl, wr = self.w_l, self.w_r
        x, y, th = self.x, self.y, self.theta
        enc_l, enc_r = self.enc_l, self.enc_r
        acc = 0.0
        # Collision checks only when an obstacle is within reach during this call.
        reach = (max(abs(wl), abs(wr), abs(cmd_l), abs(cmd_r)) * 1.2 + 5.0) * dt_total + 1.0
        check = self._near_obstacle(x, y, r, reach)
        if not check and wl == cmd_l and wr == cmd_r and n > 1:
            # Steady wheels and nothing near: one midpoint-heading arc step is exact
            # to well below a micrometre over a 5 ms step, no need for substeps.
            n, h = 1, dt_total
        cos, sin = math.cos, math.sin
        gl = gr = 0.0
        for _ in range(n):
            if wl != cmd_l:
                dv = _servo_dv(wl, cmd_l, k, up, down)
                wl += dv
                acc += abs(dv)
            if wr != cmd_r:
                dv = _servo_dv(wr, cmd_r, k, up, down)
                wr += dv
                acc += abs(dv)
            enc_l += wl * h
            enc_r += wr * h
            gl = wl * gl_k * (rev if wl < 0 else 1.0)
            gr = wr * gr_k * (rev if wr < 0 else 1.0)
            if slip_k:
                e = abs(wl) - onset
                if e > 0:
                    gl *= 1.0 - slip_k * e * e
                e = abs(wr) - onset
                if e > 0:
                    gr *= 1.0 - slip_k * e * e
            v = 0.5 * (gl + gr)
            om = (gr - gl) / base
            thm = th + 0.5 * om * h
            nx = x + v * h * cos(thm)
            ny = y + v * h * sin(thm)
            if check and v != 0.0:
                pen_new = penetration(self.floor, nx, ny, r, self._others)
                if pen_new > 0.0 and pen_new > penetration(self.floor, x, y, r, self._others) + 1e-9:
                    nx, ny = x, y  # blocked: the body stops, the wheels spin
            x, y, th = nx, ny, th + om * h
        self.enc_l, self.enc_r = enc_l, enc_r
        self.ground_l, self.ground_r = gl, gr
        self.w_l, self.w_r = wl, wr
        self.x, self.y = x, y
        self.heading_total += th - self.theta
        self.theta = (th + math.pi) % (2 * math.pi) - math.pi
        self._acc_l += acc
        self.t = t1
        if wl == 0.0 and wr == 0.0 and cmd_l == 0.0 and cmd_r == 0.0:
            self.ground_l = self.ground_r = 0.0

    def _near_obstacle(self, x: float, y: float, r: float, reach: float) -> bool:
        """Could the disc touch an end stop or a robot within `reach` mm of travel?"""
        for ox, oy, orad in self._others:
            if math.hypot(x - ox, y - oy) - r - orad < reach + 2 * reach:  # they move too
                return True
        # End stops are static: keep a lower bound of the clearance, refreshed only
        # when the robot has travelled most of it away.
        fx, fy, clear = self._floor_clear
        if clear - math.hypot(x - fx, y - fy) >= reach:
            return False
        clear = -penetration(self.floor, x, y, r, (), 1e9)
        self._floor_clear = (x, y, clear)
        return clear < reach

    def _slip_noise(self, dt: float) -> None:
        """OU slip noise, advanced on the sensor tick (its time constant is much longer)."""
        p = self.p
        if p.slip_noise_sigma <= 0:
            return
        a = min(1.0, dt / p.slip_noise_tau_s)
        kk = p.slip_noise_sigma * math.sqrt(a * (2.0 - a))
        g = self.rng.gauss
        self.noise_l = self.noise_l * (1.0 - a) + kk * g(0.0, 1.0)
        self.noise_r = self.noise_r * (1.0 - a) + kk * g(0.0, 1.0)

    def _sensor_tick(self) -> None:
        """What the Create does every 15 ms: encoders -> deltas, bumps, cliffs, battery."""
        p = self.p
        q = p.encoder_mm_per_count
        cl = int(math.floor(self.enc_l / q))
        cr = int(math.floor(self.enc_r / q))
        dl, dr = cl - self._cnt_l, cr - self._cnt_r
        self._cnt_l, self._cnt_r = cl, cr
        if dl or dr:
            self.dist_acc += 0.5 * (dl + dr) * q
            self.angle_acc_deg += math.degrees((dr - dl) * q / p.wheelbase_mm)
            # Create 2 counts are not quadrature: the direction comes from the command.
            self.counts_l = (self.counts_l + (abs(dl) if self.cmd_l >= 0 else -abs(dl))) & 0xFFFF
            self.counts_r = (self.counts_r + (abs(dr) if self.cmd_r >= 0 else -abs(dr))) & 0xFFFF
        key = (self.x, self.y, self.theta)
        bkey = (key, self._others)
        if bkey != self._bump_key:   # nothing moved: the contacts are what they were
            self._bump_key = bkey
            self.bumps = bumper_bits(self.floor, self.x, self.y, self.theta, p.radius_mm, self._others)
        if key != self._cliff_pose:
            self._cliff_pose = key
            self._docked_key = None
            c, s = math.cos(self.theta), math.sin(self.theta)
            lo, hi = p.cliff_tape_signal, p.cliff_floor_signal
            for i, (f, l) in enumerate(p.cliff_positions):
                cov = self.floor.tape_coverage(self.x + f * c - l * s, self.y + f * s + l * c,
                                               p.cliff_spot_radius_mm)
                self.cliff_base[i] = hi + (lo - hi) * cov
        self._battery(p.sensor_period_s)
        if self.moving:
            self._slip_noise(p.sensor_period_s)

    def _battery(self, dt: float) -> None:
        p = self.p
        docked = None
        if self.charging_possible():
            if self._docked_key is None:   # only while standing, once per pose
                self._docked_key = True
                self._docked = self.floor.docked_station(self.pose)
            docked = self._docked
        at_charger = docked in self.floor.chargers
        self.charging_sources = 0x02 if at_charger else 0
        acc = (self._acc_l + self._acc_r) / dt
        self._acc_l = self._acc_r = 0.0
        draw = p.idle_current_ma + p.motor_current_ma_per_mm_s * (abs(self.w_l) + abs(self.w_r)) \
            + p.accel_current_ma * acc
        if at_charger and self.allow_charging:
            pct = 100.0 * self.charge_mah / self.capacity_mah
            if pct >= 99.9:
                self.charging_state, inflow = 3, 0.0 + draw  # trickle: holds full
            elif pct >= p.trickle_above_pct:
                self.charging_state, inflow = 3, 0.1 * p.charge_current_ma
            else:
                self.charging_state, inflow = 2, p.charge_current_ma
            self.current_ma = inflow - draw
        else:
            self.charging_state = 0
            self.current_ma = -draw
        self.charge_mah = min(self.capacity_mah, max(0.0, self.charge_mah + self.current_ma * dt / 3600.0))
        target_t = 24.0 + 0.004 * abs(self.current_ma) + (6.0 if self.charging_state == 2 else 0.0)
        self.temperature_c += (target_t - self.temperature_c) * min(1.0, dt / 120.0)

    def charging_possible(self) -> bool:
        return bool(self.floor.chargers) and self.w_l == 0.0 and self.w_r == 0.0

    @property
    def battery_pct(self) -> float:
        return 100.0 * self.charge_mah / self.capacity_mah

    @property
    def voltage_mv(self) -> int:
        soc = self.charge_mah / self.capacity_mah
        # NiMH 12 cells: ~12.0 V empty .. ~16.4 V full, plus the IR drop of the current.
        v = 12.0 + 3.6 * soc + 0.8 * soc ** 8 + self.p.internal_resistance_ohm * self.current_ma / 1000.0
        return int(max(0.0, v) * 1000.0)


def _servo_dv(w: float, target: float, k: float, up: float, down: float) -> float:
    """One substep of the wheel servo: first order toward target, rate-limited
    (speeding up, away from zero, by `up`; braking by `down`)."""
    err = target - w
    if -1.0 < err < 1.0:   # the last 1 mm/s: the servo holds/brakes fully
        return err
    dv = err * k
    lim = up if (w >= 0 and dv > 0) or (w <= 0 and dv < 0) else down
    if dv > lim:
        return lim
    if dv < -lim:
        return -lim
    return dv
