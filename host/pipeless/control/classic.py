"""The 2015 controller (seed §4.3.2.2): rotate–translate–rotate with P control.

Phases per intermediate point: rotate toward the point, translate to it; after the last
point rotate to the final heading. Gains and thresholds are the seed's: rotation gain 4e-4,
translation gain 15e-3, a phase ends within 2° (rotation) or 7 cm (translation).

The seed does not state the units its gains act on. We read them as
  ω [rad/s] = 4e-4 · Δφ [mrad]        (i.e. 0.4 s⁻¹)
  V [m/s]   = 15e-3 · ρ [cm]          (i.e. 1.5 s⁻¹, saturating at the 200 mm/s limit)
which gives the slow, stable turns and the brisk translations the report describes; with
the gains read in SI units the robot would not move at all.

Rotations are in place (ω_R = −ω_L); translations are straight (ω_R = ω_L) with no heading
correction, as in the seed. `rotating` tells the executor that the plant must pause.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .geometry import Pose2, distance, wrap
from .limits import WheelLimiter

ROTATION_GAIN = 4e-4        # per mrad → rad/s
TRANSLATION_GAIN = 15e-3    # m/s per cm
ROTATION_DONE_RAD = math.radians(2.0)
TRANSLATION_DONE_MM = 70.0


@dataclass
class ClassicController:
    waypoints: list[tuple[float, float]]   # intermediate points, the last one the destination
    final_heading: float | None
    limiter: WheelLimiter
    max_speed_mm_s: float = 200.0
    max_turn_rad_s: float = math.radians(90)
    index: int = 0
    phase: str = "rotate"  # rotate | translate | final_rotate | done
    log: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self._last: float | None = None
        self._braking = False
        if not self.waypoints:
            self.phase = "final_rotate" if self.final_heading is not None else "done"

    @property
    def rotating(self) -> bool:
        return self.phase in ("rotate", "final_rotate")

    @property
    def done(self) -> bool:
        return self.phase == "done"

    def step(self, now: float, pose: Pose2) -> tuple[float, float]:
        dt = 0.0 if self._last is None else max(0.0, now - self._last)
        self._last = now
        if self._braking:
            # Phases are separated by a full stop: the seed never mixes rotation and translation.
            if abs(self.limiter.left) > 1e-6 or abs(self.limiter.right) > 1e-6:
                return self.limiter.command(0.0, 0.0, dt)
            self._braking = False
        for _ in range(3):  # a phase may end at once; fall through to the next one
            if self.phase == "done":
                return self.limiter.command(0.0, 0.0, dt)
            if self.phase in ("rotate", "final_rotate"):
                if self.phase == "rotate":
                    tx, ty = self.waypoints[self.index]
                    if distance(pose, (tx, ty)) <= TRANSLATION_DONE_MM:
                        self._next_point(now)
                        continue
                    target = math.atan2(ty - pose[1], tx - pose[0])
                else:
                    target = self.final_heading
                err = wrap(target - pose[2])
                if abs(err) <= ROTATION_DONE_RAD:
                    self.log.append((now, self.phase, self.index))
                    if self.phase == "rotate":
                        self.phase = "translate"
                    else:
                        self.phase = "done"
                    self._braking = True
                    return self.limiter.command(0.0, 0.0, dt)
                w = ROTATION_GAIN * err * 1000.0
                w = max(-self.max_turn_rad_s, min(self.max_turn_rad_s, w))
                return self.limiter.command(0.0, w, dt)
            if self.phase == "translate":
                tx, ty = self.waypoints[self.index]
                rho = distance(pose, (tx, ty))
                # Past the point (it is behind us): translation is over.
                ahead = (tx - pose[0]) * math.cos(pose[2]) + (ty - pose[1]) * math.sin(pose[2])
                if rho <= TRANSLATION_DONE_MM or ahead < 0:
                    self.log.append((now, "translate", self.index))
                    self._next_point(now)
                    self._braking = True
                    return self.limiter.command(0.0, 0.0, dt)
                v = min(self.max_speed_mm_s, TRANSLATION_GAIN * (rho / 10.0) * 1000.0)
                return self.limiter.command(v, 0.0, dt)
        return self.limiter.command(0.0, 0.0, dt)

    def _next_point(self, now: float) -> None:
        self.index += 1
        if self.index >= len(self.waypoints):
            self.index = len(self.waypoints) - 1
            self.phase = "final_rotate" if self.final_heading is not None else "done"
        else:
            self.phase = "rotate"
