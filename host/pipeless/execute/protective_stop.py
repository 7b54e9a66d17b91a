"""The protective stop: the last line between a wrong plan (or a wrong pose) and a collision.

Plans keep AGVs apart and the executor follows them, so in a good run this never acts. It
is what stops an AGV whose commanded motion would close on another AGV faster than it
can still brake before the two footprints touch, whatever the reason (a move run alone
towards a goal someone stands on, a pose estimate off, a bug). Like a laser scanner's
protective field on an industrial AGV, the field grows with the closing speed: at rest
only contact counts; at v it adds the distance the AGV needs to stop (v²/2a at the
plant's acceleration) and what it covers in one command latency.

Turning in place never triggers it (a Create's footprint is a circle), nor does driving
away from the other AGV, so a stopped AGV can always back off or turn.
"""

from __future__ import annotations

import math

from ..model.pose import Pose

LATENCY_S = 0.15     # command to wheels: one control period, the radio and the firmware's poll
CLEARANCE_MM = 20.0  # footprints still this far apart when the AGV has braked


def _toward(pose: Pose, v: float, other: Pose) -> float:
    """The component (mm/s) of driving at v along pose's heading that points at `other`."""
    dx, dy = other[0] - pose[0], other[1] - pose[1]
    d = math.hypot(dx, dy)
    if d < 1e-6:
        return abs(v)
    return v * (math.cos(pose[2]) * dx + math.sin(pose[2]) * dy) / d


def protective_field_mm(footprint_mm: float, closing_mm_s: float, accel_mm_s2: float) -> float:
    """Centre distance below which an AGV closing at this speed must stop now."""
    c = max(0.0, closing_mm_s)
    return footprint_mm + CLEARANCE_MM + c * LATENCY_S + c * c / (2.0 * accel_mm_s2)


def blocking_agv(pose: Pose, left: float, right: float, others: dict[str, tuple[Pose, float]],
                 footprint_mm: float, accel_mm_s2: float) -> str | None:
    """The AGV that commanding (left, right) from `pose` would run into, or None.

    `others`: name → (pose, its current forward speed). The closing speed is this AGV's
    commanded motion towards the other less the other's motion away from it, so following
    an AGV that drives on is fine, and an AGV already inside the field may still drive
    anywhere that does not bring it closer."""
    v = (left + right) / 2.0
    if abs(v) < 1.0:
        return None
    worst, worst_margin = None, 0.0
    for name, (other, v_other) in others.items():
        own = _toward(pose, v, other)
        if own <= 0.0:
            continue
        away = -_toward(other, v_other, pose)
        closing = own - max(0.0, away)
        d = math.hypot(other[0] - pose[0], other[1] - pose[1])
        margin = protective_field_mm(footprint_mm, closing, accel_mm_s2) - d
        if margin > worst_margin:
            worst, worst_margin = name, margin
    return worst
