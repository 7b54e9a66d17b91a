"""The LED marker PCBs on the robots (Garza et al., Advanced AGV Drive Control in a Pipeless Plant,
group project report, TU Dortmund, April 2015, figure 21) as geometry in the robot frame.

Every PCB carries the same main triangle: an isosceles triangle whose apex points along the
robot's heading (the apex is the vertex opposite the short base). Identity comes from the
extra LEDs: robot I has none, robot II one on the left of the heading, robot III one on the
right, robot IV both. II and III have the same LED count; the sign of the cross product of the
heading vector with the vector from the base midpoint to the extra LED tells them apart
(positive: left, robot II; negative: right, robot III), as in §5.2.4 of that report.

Robot frame: origin at the robot centre, x forward (heading), y to the left, mm. Every pair of
LEDs on one PCB is ≥ 95 mm apart so blobs never merge, and no three LEDs other than the main
triangle form a triangle of the main triangle's shape.
"""

from __future__ import annotations

import numpy as np

from ..model.create import MARKED_ROBOT_IDS

APEX = (90.0, 0.0)
BASE_LEFT = (-50.0, 60.0)
BASE_RIGHT = (-50.0, -60.0)
EXTRA_LEFT = (40.0, 90.0)
EXTRA_RIGHT = (40.0, -90.0)

# The uncovered XBee radio's LED (same colour as the markers): a distractor the localizer must
# tolerate. Not part of any pattern.
XBEE_LED = (-110.0, -20.0)

TRIANGLE = np.array([APEX, BASE_LEFT, BASE_RIGHT])
# Sorted side lengths of the main triangle (base, leg, leg).
TRIANGLE_SIDES = tuple(float(v) for v in np.sort([
    np.hypot(*np.subtract(BASE_LEFT, BASE_RIGHT)),
    np.hypot(*np.subtract(APEX, BASE_LEFT)),
    np.hypot(*np.subtract(APEX, BASE_RIGHT)),
]))

# robot id → which extra LEDs its PCB carries.
EXTRAS = {1: (), 2: ("left",), 3: ("right",), 4: ("left", "right")}
EXTRA_POS = {"left": EXTRA_LEFT, "right": EXTRA_RIGHT}
assert tuple(sorted(EXTRAS)) == MARKED_ROBOT_IDS, "the plant check accepts exactly the ids drawn here"


def pattern_points(robot_id: int) -> np.ndarray:
    """N×2 LED positions (robot frame, mm) of a robot's PCB: triangle first, then extras."""
    if robot_id not in EXTRAS:
        raise KeyError(f"no LED pattern for robot id {robot_id} (known: {sorted(EXTRAS)})")
    pts = [APEX, BASE_LEFT, BASE_RIGHT] + [EXTRA_POS[e] for e in EXTRAS[robot_id]]
    return np.array(pts, dtype=np.float64)


def id_from_extras(extras: frozenset[str] | set[str]) -> int | None:
    """The robot id whose PCB has exactly these extra LEDs, or None."""
    for rid, ex in EXTRAS.items():
        if set(ex) == set(extras):
            return rid
    return None


def to_plant(points_robot: np.ndarray, x: float, y: float, theta: float) -> np.ndarray:
    """Robot-frame points (N×2) to plant-frame points for a robot at (x, y, theta)."""
    c, s = np.cos(theta), np.sin(theta)
    p = np.asarray(points_robot, dtype=np.float64)
    return np.column_stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]])
