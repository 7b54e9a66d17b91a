"""Whether turning in place would sweep a cliff sensor over a dock lane's tape.

The Create's cliff sensors sit on a circle of ~155 mm around its centre (model/create.py).
A turn in place sweeps them around it; in Safe mode a dark tape under one while a wheel
drives forward drops the Create to Passive (the firmware reports MODE_CHANGE and the leg
fails). A route may end a straight run close to a lane's tape (the planner keeps the body
clear of the lane, not the sensors' circle), so before such a turn the bridge backs off
along its heading, the way it came, until the sweep is clear.
"""

from __future__ import annotations

import math

from ..model.create import CLIFF_SENSORS_MM, CLIFF_SPOT_RADIUS_MM

Tape = tuple[tuple[float, float], tuple[float, float], float]   # centre line ends, half width
# A sensor's spot touching the tape is what counts: a lane mouth leaves the side sensors
# ~10 mm off the tapes, and the small alignment turns there must not count as sweeps.
CLEARANCE_MM = 0.0
STEP_RAD = math.radians(2.0)
BACK_STEP_MM = 20.0
BACK_MAX_MM = 300.0


def plant_tapes(plant) -> list[Tape]:
    """Every dock lane's tape lines in the plant."""
    return [(a, b, st.tape_width_mm / 2.0) for st in plant.stations.values()
            for a, b in st.tape_lines()]


def _distance(px: float, py: float, tape: Tape) -> float:
    (ax, ay), (bx, by), _ = tape
    dx, dy = bx - ax, by - ay
    n = dx * dx + dy * dy
    u = 0.0 if n == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / n))
    return math.hypot(px - (ax + u * dx), py - (ay + u * dy))


def turn_sweeps_tape(pose: tuple[float, float, float], angle: float, tapes: list[Tape]) -> bool:
    """True if turning in place by `angle` (rad, counter-clockwise positive) from `pose`
    brings any cliff sensor within its spot and CLEARANCE_MM of a tape."""
    x, y, th = pose
    near = [t for t in tapes if _distance(x, y, t) < 160.0 + t[2] + CLIFF_SPOT_RADIUS_MM + CLEARANCE_MM]
    if not near:
        return False
    steps = max(1, int(math.ceil(abs(angle) / STEP_RAD)))
    for k in range(steps + 1):
        a = th + angle * k / steps
        c, s = math.cos(a), math.sin(a)
        for f, lft in CLIFF_SENSORS_MM:
            px, py = x + f * c - lft * s, y + f * s + lft * c
            if any(_distance(px, py, t) < t[2] + CLIFF_SPOT_RADIUS_MM + CLEARANCE_MM for t in near):
                return True
    return False


def back_off_for_turn(pose: tuple[float, float, float], target: tuple[float, float] | None,
                      theta: float | None, tapes: list[Tape]) -> float | None:
    """How far (mm, > 0) to reverse along the heading so that the turn toward `target` (or to
    heading `theta`) sweeps no tape; 0.0 if it sweeps none from here, None if no back-off up
    to BACK_MAX_MM clears it."""
    x, y, th = pose
    d = 0.0
    while d <= BACK_MAX_MM:
        bx, by = x - d * math.cos(th), y - d * math.sin(th)
        goal = theta if target is None else math.atan2(target[1] - by, target[0] - bx)
        angle = (goal - th + math.pi) % (2 * math.pi) - math.pi
        if not turn_sweeps_tape((bx, by, th), angle, tapes):
            return d
        d += BACK_STEP_MM
    return None
