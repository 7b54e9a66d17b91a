"""Trajectory following that turns while moving, and a precise final approach to a pose.

`MoveFollower` drives one AGV along one planned move:

1. TRACK — a Kanayama-type tracking law follows the timed reference
   (v = v_r·cos e_θ + k_x·e_x, ω = ω_r + v_r·k_y·e_y + k_θ·sin e_θ, errors in the robot
   frame). The reference clock runs at a rate r ∈ [0, 1] of plan time: it slows when the
   robot lags, and it decelerates smoothly to a stop in front of a *hold point* (an arc
   length the executor does not yet allow the AGV to pass, from the dependency graph).
   Planned waits are skipped (the reference jumps to where it moves again) once the robot
   has caught up with it: only the holds enforce waiting (see `step`).
2. LANE — for a move that ends at a dock lane's mouth (`lane` given): the AGV aligns its
   heading at the mouth (turning there cannot reach a tape), drives the straight onto the
   approach pose steering its lateral error out while driving (pure pursuit on the lane
   line), backs an overshoot out straight, and backs up to drive in again when a lateral
   error is left or a turn in place would sweep a cliff sensor over a tape (in Safe mode
   that drops the Create to Passive); after a MODE_CHANGE it backs straight off the tape.
   Then ALIGN (only where `Lane.turn_safe`) and SETTLE as below.
2'. FINAL (no lane: park places) — a polar-coordinate pose controller (ρ, α, β;
   Astolfi / Siegwart) brings the AGV toward the goal pose at low speed, reversing if
   the goal is behind it; within `fine_radius_mm` it turns to face the goal point and
   then drives straight onto it.
3. ALIGN — in-place rotation to the goal heading once the position is within tolerance.
4. SETTLE — wheels stopped while the estimator collects fresh camera fixes; then the pose
   is checked against the tolerance (10 mm / 1° by default) and FINAL is retried (bounded)
   if it is out. DONE carries `within_tolerance`.

Wheel commands go through WheelLimiter (200 mm/s per wheel, acceleration limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..model.create import HANDOVER_HEADING_TOL_RAD, HANDOVER_POS_TOL_MM
from ..model.pose import Pose
from .geometry import CLIFF_SPOT_MM, distance, relative, sensor_points, wrap
from .limits import WheelLimiter
from .trajectory import TimedPath


@dataclass
class FollowerConfig:
    pos_tol_mm: float = HANDOVER_POS_TOL_MM
    heading_tol_rad: float = HANDOVER_HEADING_TOL_RAD
    # Aim inside the tolerance so that estimate noise does not put the true pose outside.
    aim_fraction: float = 0.5
    verify_fraction: float = 0.6
    k_x: float = 1.2          # 1/s
    k_y: float = 6e-5         # 1/mm² (times v_r in mm/s → rad/s per mm)
    k_theta: float = 2.0      # 1/s
    max_lag_mm: float = 60.0  # reference pauses when the robot is this far behind it
    hold_decel_mm_s2: float = 150.0
    rate_rise_per_s: float = 1.0
    final_speed_mm_s: float = 70.0
    final_turn_rad_s: float = 0.6
    k_rho: float = 0.9
    k_alpha: float = 3.5
    k_beta: float = -1.2
    align_gain: float = 1.5
    align_min_rad_s: float = 0.02
    settle_s: float = 0.6
    fine_radius_mm: float = 150.0   # inside this, FINAL turns and drives separately
    # Near a dock lane a spin on the spot can sweep the cliff sensors over the tape, so
    # small bearing errors are steered out while driving; only large ones turn in place.
    fine_turn_start: float = math.radians(50)
    fine_turn_stop: float = math.radians(10)
    fine_min_mm_s: float = 6.0
    final_attempts: int = 8
    final_timeout_s: float = 40.0
    # Planned waits the executor's dependency holds do not need are skipped (see step).
    skip_idle: bool = True
    skip_idle_mm: float = 25.0
    # Lane approach (Lane given): the straight from the mouth onto the approach pose.
    lane_speed_mm_s: float = 180.0
    lane_decel_mm_s2: float = 150.0
    lane_slow_mm_s: float = 80.0
    lane_lookahead_mm: float = 80.0
    lane_mouth_heading_stop_rad: float = math.radians(1.0)
    lane_max_turn_rad_s: float = 0.5
    lane_mouth_heading_rad: float = math.radians(4.0)
    lane_max_bearing_rad: float = math.radians(8.0)
    lane_backoff_mm: float = 150.0
    tape_margin_mm: float = 4.0


@dataclass(frozen=True)
class Lane:
    """A dock lane's geometry as the final approach needs it: the approach pose (the goal),
    the two tapes (centre lines ±offset, from `tape_start_mm` along the lane heading) and the
    mouth MOUTH mm out, where a turn in place cannot reach a tape."""

    approach: Pose
    tape_offset_mm: float = 160.0
    tape_half_width_mm: float = 9.5
    tape_start_mm: float = -100.0
    mouth_mm: float = 300.0

    def on_tape(self, g: Pose, margin: float) -> bool:
        """Would a cliff sensor see tape with the robot at g (in the approach frame)?"""
        for x, y in sensor_points(g):
            if x >= self.tape_start_mm - CLIFF_SPOT_MM - margin and \
                    abs(abs(y) - self.tape_offset_mm) <= self.tape_half_width_mm + CLIFF_SPOT_MM + margin:
                return True
        return False

    def turn_safe(self, g: Pose, dtheta: float, margin: float) -> bool:
        """Can the robot at g turn in place by dtheta without a sensor crossing a tape?"""
        n = max(1, int(abs(dtheta) / math.radians(0.5)) + 1)
        return not any(self.on_tape((g[0], g[1], g[2] + dtheta * i / n), margin) for i in range(n + 1))


def tracking_command(pose: Pose, ref: Pose, v_r: float, w_r: float, cfg: FollowerConfig) -> tuple[float, float]:
    ex, ey, eth = relative(pose, ref)
    v = v_r * math.cos(eth) + cfg.k_x * ex
    w = w_r + v_r * cfg.k_y * ey + cfg.k_theta * math.sin(eth)
    return v, w


def polar_command(pose: Pose, goal: Pose, cfg: FollowerConfig) -> tuple[float, float]:
    """Polar-coordinate pose controller toward `goal`, forward or backward."""
    gx, gy, gth = relative(goal, pose)  # robot pose in the goal frame
    rho = math.hypot(gx, gy)
    alpha = wrap(math.atan2(-gy, -gx) - gth)
    direction = 1.0
    if abs(alpha) > math.pi / 2:  # goal behind: drive backwards
        direction = -1.0
        alpha = wrap(alpha + math.pi)
    beta = wrap(-gth - alpha)
    v = direction * cfg.k_rho * rho
    w = cfg.k_alpha * alpha + cfg.k_beta * beta
    v = max(-cfg.final_speed_mm_s, min(cfg.final_speed_mm_s, v))
    w = max(-cfg.final_turn_rad_s, min(cfg.final_turn_rad_s, w))
    return v, w


@dataclass
class MoveFollower:
    path: TimedPath
    limiter: WheelLimiter
    cfg: FollowerConfig = field(default_factory=FollowerConfig)
    goal: Pose | None = None  # default: the path's last pose (the approach pose with a lane)
    lane: Lane | None = None   # the path ends at this lane's mouth: drive the straight in

    def __post_init__(self) -> None:
        if self.goal is None:
            self.goal = self.lane.approach if self.lane is not None else self.path.end
        self.lane_phase = "mouth"
        self._trim_at = -math.inf
        self._backoffs = 0
        self.mode_changes = 0
        self.idle_skipped_s = 0.0
        self.state = "track"
        self.tau = self.path.t0
        self.rate = 0.0
        self.s_robot = 0.0
        self.s_ref = 0.0
        self.attempts = 0
        self.within_tolerance = False
        self.final_error: tuple[float, float] | None = None
        self._last: float | None = None
        self._settle_until = 0.0
        self._final_started: float | None = None
        self._fine_turning = False

    @property
    def done(self) -> bool:
        return self.state == "done"

    def on_mode_change(self, now: float) -> None:
        """The Create dropped to Passive (a cliff sensor on a tape while driving forward;
        the firmware takes Safe mode back). In the lane: back straight off the tape, then
        drive in again; reversing cannot trip the cliff reflex."""
        self.mode_changes += 1
        if self.state in ("lane", "settle") and self.lane is not None:
            self.state = "lane"
            self.lane_phase = "backoff"
            self._backoffs += 1
        self.limiter.reset()

    def step(self, now: float, pose: Pose, hold_s: float | None = None,
             hold_tau: float | None = None, entry_ok: bool = True) -> tuple[float, float]:
        """Wheel speeds (left, right) mm/s for this control period.

        hold_s / hold_tau: the reference must not pass this arc length / plan time (a
        dependency not met yet); it decelerates to a stop in front of it.
        entry_ok: with a lane, whether the AGV may leave the mouth for the lane yet (the
        next dock's conditions hold)."""
        dt = 0.0 if self._last is None else max(0.0, now - self._last)
        self._last = now
        if self.state == "track":
            return self._track_step(now, pose, dt, hold_s, hold_tau)
        if self.state == "lane":
            if self._final_started is None:
                self._final_started = now
            if now - self._final_started > self.cfg.final_timeout_s:
                return self._finish(now, pose)
            return self._lane_step(now, pose, dt, entry_ok)
        if self.state == "final":
            cmd = self._final_step(now, pose, dt)
            if cmd is not None:
                return cmd
        if self.state == "align":  # also right after the final approach got there
            return self._align_step(now, pose, dt)
        if self.state == "settle":
            return self._settle_step(now, pose, dt)
        return self.limiter.command(0.0, 0.0, dt)

    def _track_step(self, now: float, pose: Pose, dt: float, hold_s: float | None,
                    hold_tau: float | None) -> tuple[float, float]:
        """Follow the timed reference, slowed by lag and by a hold; at its end go on to the
        lane approach or the final approach."""
        cfg = self.cfg
        self.s_robot = self.path.nearest_s(pose, self.s_robot)
        ref = self.path.sample(self.tau)
        self.s_ref = ref.s
        target = 1.0
        # Lag: how far the robot is behind the reference point along the reference's
        # direction of travel (an arc-length difference would be fooled by paths that
        # come back over themselves).
        rel = relative(ref.pose, pose)
        lag = -rel[0] if ref.v >= 0 else rel[0]
        lag = max(lag, math.hypot(rel[0], rel[1]) - cfg.max_lag_mm) if ref.v != 0 else lag
        if lag > cfg.max_lag_mm / 2:
            target = max(0.0, 1.0 - (lag - cfg.max_lag_mm / 2) / (cfg.max_lag_mm / 2))
        if hold_s is not None:
            room = hold_s - ref.s
            v_allow = math.sqrt(2 * cfg.hold_decel_mm_s2 * max(room, 0.0))
            if abs(ref.v) > 1e-6:
                target = min(target, v_allow / abs(ref.v))
            elif room <= 0 and self.tau < self.path.t_end:
                # Standing or turning in place at the hold point: a turn is allowed only
                # if it stays before the hold point, which it does (no translation).
                pass
        self.rate = min(target, self.rate + cfg.rate_rise_per_s * dt) if target > self.rate else target
        tau_max = self.path.t_end if hold_tau is None else max(self.tau, min(hold_tau, self.path.t_end))
        self.tau = min(tau_max, self.tau + self.rate * dt)
        if cfg.skip_idle:
            # A planned wait is only needed where a dependency gates the waypoint after
            # it, and the executor's hold (tau_max) enforces that; running ahead of the
            # clock is the same as the others being late, which the graph keeps safe.
            # Skip it once the robot has caught up with the waiting reference.
            t_move = self.path.idle_end(self.tau)
            if t_move > self.tau:
                here = self.path.sample(self.tau).pose
                if distance(pose, here) <= cfg.skip_idle_mm and abs(wrap(pose[2] - here[2])) <= 0.15:
                    jump = min(t_move, tau_max)
                    self.idle_skipped_s += max(0.0, jump - self.tau)
                    self.tau = max(self.tau, jump)
        ref = self.path.sample(self.tau)
        self.s_ref = ref.s
        v, w = tracking_command(pose, ref.pose, ref.v * self.rate, ref.w * self.rate, cfg)
        held = ((hold_s is not None and hold_s < self.path.length - 1e-6)
                or (hold_tau is not None and hold_tau < self.path.t_end - 1e-6))
        if self.tau >= self.path.t_end and not held:
            self.state = "lane" if self.lane is not None else "final"
            self._final_started = now
        return self.limiter.command(v, w, dt)

    def _final_step(self, now: float, pose: Pose, dt: float) -> tuple[float, float] | None:
        """Drive onto the goal position: polar control far out, fine control near it; None
        once there (the state is "align" then, and aligning starts in this same period)."""
        cfg = self.cfg
        if self._final_started is None:
            self._final_started = now
        rho = distance(pose, self.goal)
        if rho <= cfg.pos_tol_mm * cfg.aim_fraction:
            self.state = "align"
            return None
        if now - self._final_started > cfg.final_timeout_s:
            return self._finish(now, pose)
        if rho > cfg.fine_radius_mm:
            v, w = polar_command(pose, self.goal, cfg)
            return self.limiter.command(v, w, dt)
        return self.limiter.command(*self._fine(pose, rho), dt)

    def _align_step(self, now: float, pose: Pose, dt: float) -> tuple[float, float]:
        """Turn in place onto the goal heading (back to the final approach if pushed off)."""
        cfg = self.cfg
        rho = distance(pose, self.goal)
        err = wrap(self.goal[2] - pose[2])
        if rho > cfg.pos_tol_mm * 0.9:
            self.state = "final"
            return self.limiter.command(0.0, 0.0, dt)
        if abs(err) <= cfg.heading_tol_rad * cfg.aim_fraction:
            self.state = "settle"
            self._settle_until = now + cfg.settle_s
            return self.limiter.command(0.0, 0.0, dt)
        return self.limiter.command(0.0, self._turn_rate(err), dt)

    def _settle_step(self, now: float, pose: Pose, dt: float) -> tuple[float, float]:
        """Stand still, then verify the pose with a margin; retry or finish."""
        cfg = self.cfg
        if now >= self._settle_until and abs(self.limiter.left) < 1e-6 and abs(self.limiter.right) < 1e-6:
            pos_err = distance(pose, self.goal)
            head_err = abs(wrap(pose[2] - self.goal[2]))
            # Verify with a margin: the estimate itself is off by a few mm and tenths of a degree.
            if pos_err <= cfg.pos_tol_mm * cfg.verify_fraction and head_err <= cfg.heading_tol_rad * cfg.verify_fraction:
                self.within_tolerance = True
                return self._finish(now, pose)
            self.attempts += 1
            if self.attempts >= cfg.final_attempts:
                return self._finish(now, pose)
            if self.lane is not None:
                self.state, self.lane_phase = "lane", "trim"
            else:
                self.state = "final"
        return self.limiter.command(0.0, 0.0, dt)

    # ------------------------------------------------------------------ lane approach
    def _pursuit(self, g: Pose, v: float) -> float:
        """ω that steers onto the lane centre line (pure pursuit on a point `lookahead` ahead
        of the robot along the line, behind it when reversing), small enough that both
        wheels keep v's sign (a reversing Create never trips the cliff reflex)."""
        cfg = self.cfg
        # Reversing steers from the far end of the body: a longer look-ahead keeps it calm.
        L = cfg.lane_lookahead_mm if v >= 0 else 2.0 * cfg.lane_lookahead_mm
        aim = (g[0] + (L if v >= 0 else -L), 0.0, 0.0)
        ax, ay, _ = relative(g, aim)
        w = v * 2.0 * ay / max(ax * ax + ay * ay, 1.0)
        share = 0.9 if v >= 0 else 0.5
        cap = min(cfg.lane_max_turn_rad_s, share * abs(v) * 2.0 / self.limiter.wheelbase_mm)
        return max(-cap, min(cap, w))

    def _lane_step(self, now: float, pose: Pose, dt: float, entry_ok: bool) -> tuple[float, float]:
        """Mouth → approach pose without ever turning in place where a cliff sensor can
        reach a tape: heading aligned at the mouth, lateral error steered out while driving
        the straight, an overshoot backed out straight, and a residual lateral error fixed
        by backing up and driving in again."""
        cfg, lane = self.cfg, self.lane
        g = relative(lane.approach, pose)           # robot in the approach frame
        gx, gy, gth = g
        aim = cfg.pos_tol_mm * cfg.aim_fraction
        ph = self.lane_phase
        stop = (0.0, 0.0)
        moving = abs(self.limiter.left) > 1.0 or abs(self.limiter.right) > 1.0
        if ph == "mouth":
            if not entry_ok:
                self._final_started = now  # waiting for the lane is not approach time
                return self.limiter.command(0.0, 0.0, dt)
            bearing = max(-cfg.lane_max_bearing_rad, min(cfg.lane_max_bearing_rad,
                                                           math.atan2(-gy, cfg.lane_lookahead_mm)))
            err = wrap(bearing - gth)
            limit = cfg.lane_mouth_heading_stop_rad if self._fine_turning else cfg.lane_mouth_heading_rad
            self._fine_turning = abs(err) > limit and lane.turn_safe(g, err, cfg.tape_margin_mm)
            if self._fine_turning:
                return self.limiter.command(0.0, self._turn_rate(err), dt)
            if moving:  # a turn (planned or ours) still running down: start the straight from rest
                return self.limiter.command(0.0, 0.0, dt)
            self.lane_phase = ph = "straight"
        if ph == "straight":
            d = -gx
            if d <= aim * 0.4:
                self.lane_phase = ph = "reverse" if d < -aim * 0.4 else "trim"
            else:
                v = min(cfg.lane_speed_mm_s, math.sqrt(2 * cfg.lane_decel_mm_s2 * d), 1.5 * d + cfg.fine_min_mm_s)
                ax, ay, _ = relative(g, (gx + cfg.lane_lookahead_mm, 0.0, 0.0))
                # Slow while the heading does not point along the lane (or at the line):
                # a fast approach at an angle overshoots the line towards the other tape.
                off = max(abs(math.atan2(ay, ax)), abs(gth))
                v *= max(0.15, min(1.0, 1.0 - off / 0.2))
                return self.limiter.command(v, self._pursuit(g, v), dt)
        if ph == "reverse":
            d = gx
            if d <= aim * 0.4:
                self.lane_phase = ph = "trim"
            else:
                v = -min(cfg.lane_slow_mm_s, 1.5 * d + cfg.fine_min_mm_s)
                return self.limiter.command(v, self._pursuit(g, v), dt)
        if ph == "backoff":
            # Far enough to steer a small lateral error out on the way in again; a large
            # one (or a large heading error) back to the mouth, where turning is safe.
            far = abs(gy) > 8.0 or abs(gth) > math.radians(6.0) or self._backoffs > 1
            target = lane.mouth_mm if far else cfg.lane_backoff_mm
            d = gx + target
            if d <= 5.0:
                self.lane_phase = "mouth"
                self._fine_turning = False
                return self.limiter.command(0.0, 0.0, dt)
            v = -min(cfg.lane_slow_mm_s, math.sqrt(2 * cfg.lane_decel_mm_s2 * d), 1.5 * d + cfg.fine_min_mm_s)
            return self.limiter.command(v, self._pursuit(g, v), dt)
        # trim: stopped on the approach pose longitudinally; judge once the estimate has
        # caught up with the stop (camera latency)
        if abs(self.limiter.left) > 1e-6 or abs(self.limiter.right) > 1e-6:
            self._trim_at = now
            return self.limiter.command(*stop, dt)
        if now - self._trim_at < 0.25:
            return self.limiter.command(*stop, dt)
        if abs(gx) > aim:
            self.lane_phase = "straight" if gx < 0 else "reverse"
            return self.limiter.command(*stop, dt)
        if math.hypot(gx, gy) > cfg.pos_tol_mm * cfg.verify_fraction * 0.9:
            self.lane_phase = "backoff"   # lateral error needs travel to steer out
            self._backoffs += 1
            return self.limiter.command(*stop, dt)
        err = wrap(-gth)
        if abs(err) <= cfg.heading_tol_rad * cfg.aim_fraction:
            self.state = "settle"
            self._settle_until = now + cfg.settle_s
            return self.limiter.command(*stop, dt)
        if lane.turn_safe(g, err, cfg.tape_margin_mm):
            return self.limiter.command(0.0, self._turn_rate(err), dt)
        self.lane_phase = "backoff"
        self._backoffs += 1
        return self.limiter.command(*stop, dt)

    def _fine(self, pose: Pose, rho: float) -> tuple[float, float]:
        """Close to the goal: face the goal point (or away from it, to reverse), then drive
        straight at it. Turning and driving are kept apart so that estimate lag cannot make
        the two chase each other (a polar law near ρ = 0 would)."""
        cfg = self.cfg
        bearing = math.atan2(self.goal[1] - pose[1], self.goal[0] - pose[0])
        err = wrap(bearing - pose[2])
        direction = 1.0
        if abs(err) > math.pi / 2:
            direction, err = -1.0, wrap(err + math.pi)
        limit = cfg.fine_turn_start if not self._fine_turning else cfg.fine_turn_stop
        self._fine_turning = abs(err) > limit
        if self._fine_turning:
            return 0.0, self._turn_rate(err)
        v = direction * min(cfg.final_speed_mm_s, cfg.k_rho * rho + cfg.fine_min_mm_s) * max(0.3, math.cos(err))
        return v, max(-0.3, min(0.3, 1.5 * err))

    def _turn_rate(self, err: float) -> float:
        cfg = self.cfg
        w = cfg.align_gain * err
        w = math.copysign(max(abs(w), cfg.align_min_rad_s), err)
        return max(-cfg.final_turn_rad_s, min(cfg.final_turn_rad_s, w))

    def _finish(self, now: float, pose: Pose) -> tuple[float, float]:
        self.state = "done"
        self.final_error = (distance(pose, self.goal), abs(wrap(pose[2] - self.goal[2])))
        self.within_tolerance = (self.final_error[0] <= self.cfg.pos_tol_mm
                                 and self.final_error[1] <= self.cfg.heading_tol_rad)
        self.limiter.reset()
        return 0.0, 0.0
