"""Constants of the robots and of the hand-over that several stages must agree on, defined
once here.

WHEELBASE_MM is the firmware's (firmware/src/pl_odom.h: PL_ODOM_CREATE1_OI_WHEELBASE_MM, the
wheelbase the Create 1 uses for its own angle packet, and PL_ODOM_CREATE2_WHEELBASE_MM);
tests/host/test_model_constants.py compares them with the header.

The hand-over tolerance is where a move must leave the AGV for firmware docking to take
over: the pose controller aims for it, the executor measures every hand-over against it,
the run summary and the report show it.
"""

from __future__ import annotations

import math

WHEELBASE_MM = {"create1": 258.0, "create2": 235.0}
DEFAULT_MODEL = "create1"

HANDOVER_POS_TOL_MM = 10.0
HANDOVER_HEADING_TOL_DEG = 1.0
HANDOVER_HEADING_TOL_RAD = math.radians(HANDOVER_HEADING_TOL_DEG)

# The robot ids the ceiling camera can tell apart: each robot's LED marker PCB carries the
# same triangle plus none, one or both of two extra LEDs (vision/markers.py draws them), so
# four patterns. A plant with another robot_id could be planned but never localized.
MARKED_ROBOT_IDS = (1, 2, 3, 4)

# Where the Create's four cliff sensors look at the floor: (forward, left) of its centre, mm
# (left, front-left, front-right, right). The simulator's Create has them here; a robot that
# turns in place sweeps them around this circle (~155 mm), and in Safe mode a dark tape
# under one while a wheel drives forward stops the Create (Passive).
CLIFF_SENSORS_MM = ((77.5, 134.2), (147.4, 47.9), (147.4, -47.9), (77.5, -134.2))
CLIFF_SPOT_RADIUS_MM = 6.0

# Firmware docking attempts at one station before a run gives up on it (a failed attempt
# is backed out along the lane and approached again).
MAX_DOCK_ATTEMPTS = 3


def wheelbase_mm(model: str) -> float:
    """The wheelbase of an OI model name ("create1", "create2"); unknown names get the
    Create 1's."""
    return WHEELBASE_MM.get(model, WHEELBASE_MM[DEFAULT_MODEL])


def handover_tolerance_text() -> str:
    """"10 mm / 1°", for messages and reports."""
    return f"{HANDOVER_POS_TOL_MM:g} mm / {HANDOVER_HEADING_TOL_DEG:g}°"
