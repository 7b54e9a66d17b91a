"""Trajectory following that turns while moving, and a precise final approach to a pose.

`MoveFollower` drives one AGV along one planned move:

1. TRACK — a Kanayama-type tracking law follows the timed reference
   (v = v_r·cos e_θ + k_x·e_x, ω = ω_r + v_r·k_y·e_y + k_θ·sin e_θ, errors in the robot
   frame). The reference clock runs at a rate r ∈ [0, 1] of plan time: it slows when the
   robot lags, and it decelerates smoothly to a stop in front of a *hold point* (an arc
   length the executor does not yet allow the AGV to pass, from the dependency graph).
2. FINAL — a polar-coordinate pose controller (ρ, α, β; Astolfi / Siegwart) brings the
   AGV toward the goal pose at low speed, reversing if the goal is behind it; within
   `fine_radius_mm` it turns to face the goal point and then drives straight onto it.
3. ALIGN — in-place rotation to the goal heading once the position is within tolerance.
4. SETTLE — wheels stopped while the estimator collects fresh camera fixes; then the pose
   is checked against the tolerance (10 mm / 1° by default) and FINAL is retried (bounded)
   if it is out. DONE carries `within_tolerance`.

Wheel commands go through WheelLimiter (200 mm/s per wheel, acceleration limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .geometry import Pose2, distance, relative, wrap
from .limits import WheelLimiter
from .trajectory import TimedPath


@dataclass
class FollowerConfig:
    pos_tol_mm: float = 10.0
    heading_tol_rad: float = math.radians(1.0)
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


def tracking_command(pose: Pose2, ref: Pose2, v_r: float, w_r: float, cfg: FollowerConfig) -> tuple[float, float]:
    ex, ey, eth = relative(pose, ref)
    v = v_r * math.cos(eth) + cfg.k_x * ex
    w = w_r + v_r * cfg.k_y * ey + cfg.k_theta * math.sin(eth)
    return v, w


def polar_command(pose: Pose2, goal: Pose2, cfg: FollowerConfig) -> tuple[float, float]:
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
    goal: Pose2 | None = None  # default: the path's last pose

    def __post_init__(self) -> None:
        if self.goal is None:
            self.goal = self.path.end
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

    def step(self, now: float, pose: Pose2, hold_s: float | None = None,
             hold_tau: float | None = None) -> tuple[float, float]:
        """Wheel speeds (left, right) mm/s for this control period.

        hold_s / hold_tau: the reference must not pass this arc length / plan time (a
        dependency not met yet); it decelerates to a stop in front of it."""
        dt = 0.0 if self._last is None else max(0.0, now - self._last)
        self._last = now
        cfg = self.cfg
        if self.state == "track":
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
            ref = self.path.sample(self.tau)
            self.s_ref = ref.s
            v, w = tracking_command(pose, ref.pose, ref.v * self.rate, ref.w * self.rate, cfg)
            held = ((hold_s is not None and hold_s < self.path.length - 1e-6)
                    or (hold_tau is not None and hold_tau < self.path.t_end - 1e-6))
            if self.tau >= self.path.t_end and not held:
                self.state = "final"
                self._final_started = now
            return self.limiter.command(v, w, dt)
        if self.state == "final":
            if self._final_started is None:
                self._final_started = now
            rho = distance(pose, self.goal)
            if rho <= cfg.pos_tol_mm * cfg.aim_fraction:
                self.state = "align"
            elif now - self._final_started > cfg.final_timeout_s:
                return self._finish(now, pose)
            elif rho > cfg.fine_radius_mm:
                v, w = polar_command(pose, self.goal, cfg)
                return self.limiter.command(v, w, dt)
            else:
                return self.limiter.command(*self._fine(pose, rho), dt)
        if self.state == "align":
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
        if self.state == "settle":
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
                self.state = "final"
            return self.limiter.command(0.0, 0.0, dt)
        return self.limiter.command(0.0, 0.0, dt)

    def _fine(self, pose: Pose2, rho: float) -> tuple[float, float]:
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

    def _finish(self, now: float, pose: Pose2) -> tuple[float, float]:
        self.state = "done"
        self.final_error = (distance(pose, self.goal), abs(wrap(pose[2] - self.goal[2])))
        self.within_tolerance = (self.final_error[0] <= self.cfg.pos_tol_mm
                                 and self.final_error[1] <= self.cfg.heading_tol_rad)
        self.limiter.reset()
        return 0.0, 0.0
