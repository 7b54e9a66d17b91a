"""Wheel-speed command shaping: (v, ω) → (left, right) mm/s within speed and acceleration limits.

Saturation scales v and ω together so the commanded curvature (the path) is kept; the
acceleration limit then moves each wheel at most `accel · dt` from its last command, again
scaling both wheels by the same factor so a turn does not become a swerve.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model.create import DEFAULT_MODEL, WHEELBASE_MM


@dataclass
class WheelLimiter:
    wheelbase_mm: float = WHEELBASE_MM[DEFAULT_MODEL]
    max_wheel_mm_s: float = 200.0
    accel_mm_s2: float = 200.0
    left: float = 0.0
    right: float = 0.0

    def reset(self, left: float = 0.0, right: float = 0.0) -> None:
        self.left, self.right = left, right

    def unicycle_to_wheels(self, v: float, w: float) -> tuple[float, float]:
        half = w * self.wheelbase_mm / 2.0
        left, right = v - half, v + half
        peak = max(abs(left), abs(right))
        if peak > self.max_wheel_mm_s:
            k = self.max_wheel_mm_s / peak
            left, right = left * k, right * k
        return left, right

    def command(self, v: float, w: float, dt: float) -> tuple[float, float]:
        """Limited wheel speeds for the next `dt` seconds (updates the limiter's state)."""
        left, right = self.unicycle_to_wheels(v, w)
        step = self.accel_mm_s2 * max(dt, 1e-6)
        dl, dr = left - self.left, right - self.right
        peak = max(abs(dl), abs(dr))
        if peak > step:
            k = step / peak
            dl, dr = dl * k, dr * k
        self.left, self.right = self.left + dl, self.right + dr
        return self.left, self.right

    def wheels_to_unicycle(self, left: float, right: float) -> tuple[float, float]:
        return (left + right) / 2.0, (right - left) / self.wheelbase_mm
