"""The lane mouth: planned moves end MOUTH_MM outside a station's approach pose (see
planning_view.planning_plant); this module adds the straight entry onto the real approach
pose, and gives the undock distance that brings the AGV back out to the mouth."""

from __future__ import annotations

import math

from ..control.pose_controller import Lane
from ..control.trajectory import TimedPath
from ..planning.motion import Ramp
from .planning_view import MOUTH_MM

ENTRY_SPEED_MM_S = 150.0


def undock_distance(station) -> float:
    return station.lane_mm + MOUTH_MM


def _ramp_samples(d: float, vmax: float, acc: float, n_per_s: float = 10.0):
    r = Ramp(d, vmax, acc)
    T = r.duration
    n = max(2, int(math.ceil(T * n_per_s)))
    return [(T * i / n, r.at(T * i / n)[0]) for i in range(n + 1)]


def with_entry(path: TimedPath, station, accel: float) -> TimedPath:
    """`path` (ending at the mouth) followed by the straight drive onto station.approach."""
    ap = station.approach
    end = path.end
    dx, dy = ap.x - end[0], ap.y - end[1]
    d = math.hypot(dx, dy)
    if d < 1.0:
        return path
    samples = [(t, *p) for t, p in zip(path.t, path.poses)]
    t0 = path.t[-1]
    for tt, sv in _ramp_samples(d, ENTRY_SPEED_MM_S, accel)[1:]:
        f = sv / d
        samples.append((t0 + tt, end[0] + dx * f, end[1] + dy * f, ap.theta))
    return TimedPath(samples)


def lane_of(station) -> Lane:
    """The station's lane for the follower's final approach (mouth → approach pose)."""
    ap = station.approach
    return Lane((ap.x, ap.y, ap.theta), station.tape_offset_mm, station.tape_width_mm / 2.0,
                -100.0, MOUTH_MM)
