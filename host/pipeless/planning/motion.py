"""Motion primitives of a differential-drive AGV: straight lines and turns in place, each
driven from rest to rest with a trapezoidal (ramp) profile (Garza et al., Advanced AGV Drive Control
in a Pipeless Plant, group project report, TU Dortmund, April 2015, §3.6): accelerate at a
constant rate, cruise at the limit, decelerate at the same rate.

Rotations take real time here (the 2015 router assumed zero and paused the plant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True)
class Ramp:
    """Rest-to-rest trapezoid over `dist` (> 0) with speed limit `vmax` and accel `acc`."""
    dist: float
    vmax: float
    acc: float

    @property
    def peak(self) -> float:
        return min(self.vmax, math.sqrt(self.dist * self.acc))

    @property
    def t_acc(self) -> float:
        return self.peak / self.acc

    @property
    def duration(self) -> float:
        if self.dist <= 0:
            return 0.0
        vp, ta = self.peak, self.t_acc
        cruise = (self.dist - vp * ta) / vp
        return 2 * ta + max(0.0, cruise)

    def at(self, t: float) -> tuple[float, float]:
        """(distance travelled, speed) at time t after the start."""
        if self.dist <= 0:
            return 0.0, 0.0
        T, vp, ta, a = self.duration, self.peak, self.t_acc, self.acc
        if t <= 0:
            return 0.0, 0.0
        if t >= T:
            return self.dist, 0.0
        if t < ta:
            return 0.5 * a * t * t, a * t
        if t <= T - ta:
            return 0.5 * a * ta * ta + vp * (t - ta), vp
        r = T - t
        return self.dist - 0.5 * a * r * r, a * r


def ramp_sample(ramp: Ramp, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorized Ramp.at: (distance, speed) at times t."""
    if ramp.dist <= 0:
        return np.zeros_like(t), np.zeros_like(t)
    T, vp, ta, a = ramp.duration, ramp.peak, ramp.t_acc, ramp.acc
    t = np.clip(t, 0.0, T)
    r = T - t
    s = np.where(t < ta, 0.5 * a * t * t, np.where(t <= T - ta, 0.5 * a * ta * ta + vp * (t - ta), ramp.dist - 0.5 * a * r * r))
    v = np.where(t < ta, a * t, np.where(t <= T - ta, vp, a * r))
    return s, v


@dataclass(frozen=True)
class Piece:
    """One primitive: kind 'line' (x0,y0)→(x1,y1) at heading th (reverse: drive backwards)
    or 'turn' at (x0,y0) from heading th to th1 (signed shortest turn)."""
    kind: str
    x0: float
    y0: float
    x1: float
    y1: float
    th: float
    th1: float
    ramp: Ramp
    reverse: bool = False

    @property
    def duration(self) -> float:
        return self.ramp.duration

    def sample(self, dt: float) -> np.ndarray:
        """(n+1, 5) rows x, y, heading, v, w at 0, dt, ..., n*dt ≥ duration (clamped)."""
        dur = self.duration
        n = max(1, int(math.ceil(dur / dt - 1e-9)))
        t = np.minimum(np.arange(n + 1) * dt, dur)
        s, v = ramp_sample(self.ramp, t)
        out = np.zeros((n + 1, 5))
        if self.kind == "line":
            f = s / self.ramp.dist if self.ramp.dist > 0 else np.ones_like(s)
            out[:, 0] = self.x0 + (self.x1 - self.x0) * f
            out[:, 1] = self.y0 + (self.y1 - self.y0) * f
            out[:, 2] = self.th
            out[:, 3] = -v if self.reverse else v
        else:
            sign = 1.0 if wrap(self.th1 - self.th) >= 0 else -1.0
            out[:, 0], out[:, 1] = self.x0, self.y0
            out[:, 2] = np.arctan2(np.sin(self.th + sign * s), np.cos(self.th + sign * s))
            out[:, 4] = sign * v
        return out

    def at(self, t: float) -> tuple[float, float, float, float, float]:
        """(x, y, heading, v, w) at time t into the piece."""
        s, v = self.ramp.at(t)
        if self.kind == "line":
            f = s / self.ramp.dist if self.ramp.dist > 0 else 1.0
            return (self.x0 + (self.x1 - self.x0) * f, self.y0 + (self.y1 - self.y0) * f, self.th,
                    -v if self.reverse else v, 0.0)
        sign = 1.0 if wrap(self.th1 - self.th) >= 0 else -1.0
        return self.x0, self.y0, wrap(self.th + sign * s), 0.0, sign * v


def line(x0, y0, x1, y1, vmax, acc, reverse=False, heading=None) -> Piece:
    d = math.hypot(x1 - x0, y1 - y0)
    th = heading if heading is not None else (math.atan2(y1 - y0, x1 - x0) if d > 0 else 0.0)
    return Piece("line", x0, y0, x1, y1, th, th, Ramp(d, vmax, acc), reverse)


def turn(x, y, th0, th1, wmax, alpha) -> Piece:
    return Piece("turn", x, y, x, y, th0, th1, Ramp(abs(wrap(th1 - th0)), wmax, alpha))


def polyline_pieces(points: list[tuple[float, float]], th_start: float, th_end: float | None,
                    vmax: float, acc: float, wmax: float, alpha: float, min_turn: float = 1e-3) -> list[Piece]:
    """Turn in place toward each segment, drive it, and finally turn to th_end."""
    pieces: list[Piece] = []
    th = th_start
    for (xa, ya), (xb, yb) in zip(points, points[1:]):
        if math.hypot(xb - xa, yb - ya) < 1e-6:
            continue
        seg_th = math.atan2(yb - ya, xb - xa)
        if abs(wrap(seg_th - th)) > min_turn:
            pieces.append(turn(xa, ya, th, seg_th, wmax, alpha))
        pieces.append(line(xa, ya, xb, yb, vmax, acc))
        th = seg_th
    if th_end is not None and abs(wrap(th_end - th)) > min_turn:
        x, y = points[-1]
        pieces.append(turn(x, y, th, th_end, wmax, alpha))
    return pieces


def pieces_duration(pieces: list[Piece]) -> float:
    return sum(p.duration for p in pieces)
