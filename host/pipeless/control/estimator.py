"""Pose estimate of one AGV: firmware odometry fused with camera fixes, latency-compensated.

The firmware integrates its own pose from the Create's distance/angle deltas and reports it
in TELEMETRY (x/y/heading in its *odometry frame*, plus cumulative distance and angle). The
camera measures the pose in the *plant frame*, but each fix describes the instant of image
capture t_c and arrives some 100+ ms later.

The estimator keeps a transform C (plant ← odometry) and a short history of odometry poses
with their host times. A camera fix z taken at t_c is compared with the estimate at t_c,
C ∘ odo(t_c) — not with the estimate now — and a fraction of that innovation (a
complementary filter) is folded into C. The current pose is C ∘ odo(now), where odo(now)
extrapolates the last telemetry with the motion measured between the last two telemetry
packets, so the estimate stays smooth between packets and through camera dropouts.

Fixes inconsistent with the estimate (a mis-identified marker, a reflection) are rejected by
an innovation gate; several rejections in a row mean the estimate itself is wrong (e.g. the
robot was pushed), and the next fix resets it.

Firmware time is mapped to host time by `FirmwareClock`: the offset is the smallest
(receive − firmware) time seen, i.e. the least-delayed packet, a standard one-way estimate.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

from ..model.create import DEFAULT_MODEL, WHEELBASE_MM
from ..model.pose import Pose
from .geometry import compose, interpolate, inverse, wrap


class FirmwareClock:
    """Maps firmware milliseconds to host seconds (with 32-bit wrap of t_ms)."""

    def __init__(self, assumed_latency_s: float = 0.0) -> None:
        self.offset: float | None = None
        self.latency = assumed_latency_s
        self._last_ms: int | None = None
        self._wraps = 0

    def to_host(self, t_ms: int, received: float) -> float:
        if self._last_ms is not None and t_ms < self._last_ms - 2**31:
            self._wraps += 1
        self._last_ms = t_ms
        t_fw = (t_ms + self._wraps * 2**32) / 1000.0
        off = received - t_fw
        # Track the least-delayed packet; let the offset creep up slowly so that clock drift
        # between firmware and host does not accumulate.
        if self.offset is None or off < self.offset:
            self.offset = off
        else:
            self.offset += min(off - self.offset, 1e-4)
        return t_fw + self.offset - self.latency


@dataclass
class EstimatorConfig:
    pos_gain: float = 0.35         # fraction of the camera innovation taken per fix
    heading_gain: float = 0.25
    gate_mm: float = 120.0         # larger innovations are rejected ...
    gate_rad: float = math.radians(12)
    reset_after_rejects: int = 5   # ... unless this many in a row: then reset to the camera
    history_s: float = 3.0
    max_extrapolate_s: float = 0.6  # beyond this since the last telemetry, the estimate is stale
    wheelbase_mm: float = WHEELBASE_MM[DEFAULT_MODEL]


class PoseEstimator:
    def __init__(self, cfg: EstimatorConfig | None = None, initial: Pose | None = None) -> None:
        self.cfg = cfg or EstimatorConfig()
        self._hist: deque[tuple[float, Pose]] = deque()  # (host time, odometry pose)
        self._cmds: deque[tuple[float, float, float]] = deque()  # (host time, v, w) commanded
        self.C: Pose | None = None
        self._initial = initial
        self.last_camera: float | None = None
        self.last_odometry: float | None = None
        self.camera_fixes = 0
        self.rejected = 0
        self._rejects_in_row = 0
        self.last_innovation: tuple[float, float] = (0.0, 0.0)

    # -- inputs ----------------------------------------------------------------------------
    def on_odometry(self, t: float, x: float, y: float, heading: float) -> None:
        """Firmware-integrated pose (odometry frame) valid at host time t."""
        if self._hist and t <= self._hist[-1][0]:
            return  # duplicate or out of order
        self._hist.append((t, (x, y, heading)))
        self.last_odometry = t
        if self.C is None and self._initial is not None:
            self.C = compose(self._initial, inverse((x, y, heading)))
        while len(self._hist) > 2 and self._hist[0][0] < t - self.cfg.history_s:
            self._hist.popleft()
        while self._cmds and self._cmds[0][0] < t - self.cfg.history_s:
            self._cmds.popleft()

    def on_command(self, t: float, left: float, right: float) -> None:
        """Wheel speeds the host sent at t (used to extrapolate past the last telemetry)."""
        self._cmds.append((t, (left + right) / 2.0, (right - left) / self.cfg.wheelbase_mm))

    def on_camera(self, t_capture: float, pose: Pose) -> bool:
        """A camera fix of the capture instant. Returns False if it was rejected."""
        odo = self._odo_at(t_capture)
        if odo is None:
            return False
        self.last_camera = max(self.last_camera or t_capture, t_capture)
        if self.C is None:
            self.C = compose(pose, inverse(odo))
            self.camera_fixes += 1
            return True
        est = compose(self.C, odo)
        dx, dy = pose[0] - est[0], pose[1] - est[1]
        dth = wrap(pose[2] - est[2])
        self.last_innovation = (math.hypot(dx, dy), dth)
        if math.hypot(dx, dy) > self.cfg.gate_mm or abs(dth) > self.cfg.gate_rad:
            self._rejects_in_row += 1
            self.rejected += 1
            if self._rejects_in_row < self.cfg.reset_after_rejects:
                return False
            gp, gh = 1.0, 1.0  # the estimate has lost the robot: take the camera's word
        else:
            gp, gh = self.cfg.pos_gain, self.cfg.heading_gain
        self._rejects_in_row = 0
        corrected = (est[0] + gp * dx, est[1] + gp * dy, wrap(est[2] + gh * dth))
        self.C = compose(corrected, inverse(odo))
        self.camera_fixes += 1
        return True

    # -- outputs ---------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        return self.C is not None and bool(self._hist)

    def stale(self, now: float) -> bool:
        return self.last_odometry is None or now - self.last_odometry > self.cfg.max_extrapolate_s

    def camera_age(self, now: float) -> float:
        return math.inf if self.last_camera is None else now - self.last_camera

    def pose(self, now: float) -> Pose | None:
        if not self.ready:
            return None
        assert self.C is not None
        return compose(self.C, self._odo_at(now))

    # -- internals ---------------------------------------------------------------------------
    def _odo_at(self, t: float) -> Pose | None:
        if not self._hist:
            return None
        times = [h[0] for h in self._hist]
        if t <= times[0]:
            return self._hist[0][1]
        if t <= times[-1]:
            i = bisect.bisect_right(times, t) - 1
            (ta, pa), (tb, pb) = self._hist[i], self._hist[min(i + 1, len(times) - 1)]
            return pa if tb <= ta else interpolate(pa, pb, (t - ta) / (tb - ta))
        return self._extrapolate(times[-1], self._hist[-1][1], t)

    def _extrapolate(self, t0: float, p: Pose, t1: float) -> Pose:
        """Odometry pose past the last telemetry: continue the motion the last two telemetry
        samples measured. (Extrapolating the *commanded* speeds instead goes wrong exactly
        when it matters: a robot stopped by a bump or a cliff reflex still has speeds
        commanded.) With a single sample, the commanded speeds are all there is."""
        t1 = min(t1, t0 + self.cfg.max_extrapolate_s)
        if len(self._hist) >= 2:
            (ta, pa), (tb, pb) = self._hist[-2], self._hist[-1]
            dt = tb - ta
            if dt > 1e-6:
                rel = compose(inverse(pa), pb)
                v = math.copysign(math.hypot(rel[0], rel[1]), rel[0]) / dt
                w = rel[2] / dt
                return _advance(p[0], p[1], p[2], v, w, t1 - t0)
        v, w = 0.0, 0.0
        for tc, vc, wc in self._cmds:
            if tc <= t1:
                v, w = vc, wc
        return _advance(p[0], p[1], p[2], v, w, t1 - t0)


def _advance(x, y, th, v, w, dt):
    if dt <= 0:
        return x, y, th
    if abs(w) < 1e-9:
        return x + v * dt * math.cos(th), y + v * dt * math.sin(th), th
    th2 = th + w * dt
    r = v / w
    return x + r * (math.sin(th2) - math.sin(th)), y - r * (math.cos(th2) - math.cos(th)), wrap(th2)
