"""The lane mouth: planned moves end MOUTH_MM outside a station's approach pose (see
planning/view.py planning_plant); this module gives the lane the follower's final approach
drives (mouth → real approach pose) and the undock distance back out to the mouth."""

from __future__ import annotations

from ..control.pose_controller import Lane
from ..planning.view import MOUTH_MM


def undock_distance(station) -> float:
    return station.lane_mm + MOUTH_MM


def lane_of(station) -> Lane:
    """The station's lane for the follower's final approach (mouth → approach pose)."""
    ap = station.approach
    return Lane((ap.x, ap.y, ap.theta), station.tape_offset_mm, station.tape_width_mm / 2.0,
                -100.0, MOUTH_MM)
