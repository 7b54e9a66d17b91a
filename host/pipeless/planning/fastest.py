"""The fastest physically possible drive along a path: a lower bound on the time of a
transit, for the plan's limit (limit.py).

The planned moves stop and turn in place at every corner (motion.polyline_pieces). A
differential-drive AGV can instead turn while it moves. Here every interior corner of the
polyline becomes the widest circular arc tangent to both segments that fits (each segment
lends at most half its length to a corner at each of its ends, all of it when its other end
is the start or goal), which makes the path as short as that family allows. On an arc of
radius R the speed is capped by the turn-rate limit (v ≤ ω·R) and by the vessel's spill
limit sideways (v²/R ≤ the acceleration limit, the same limit that bounds speeding up and
slowing down); everywhere by the speed limit. The speed profile along the path is the
fastest one under those caps from rest to rest: accelerate at the limit wherever a cap and
the braking distance to the next cap allow.

Only the headings at the two ends are changed in place (a lane mouth or a park pose, where
the AGV stands): a rest-to-rest turn at the turn-rate limit with angular acceleration
2·ω/s, as the router plans it. The AGV may drive the path forwards or backwards, whichever
is faster (backwards saves the half turn after an undock).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.plant import Limits
from .motion import Piece, Ramp, wrap

STEP_MM = 5.0  # resolution of the speed profile along the path


def turn_s(angle: float, lim: Limits) -> float:
    """A rest-to-rest turn in place by |angle| (the router's turn profile)."""
    w = lim.turn_rate_rad_s
    return Ramp(abs(angle), w, 2.0 * w).duration


def leave_s(distance_mm: float, lim: Limits) -> float:
    """From rest, the least time to cover `distance_mm` straight (speeding up all the way,
    at most to the speed limit): how soon an AGV can be out of the way of the next one."""
    v, a = lim.speed_mm_s, lim.accel_mm_s2
    ramp_mm = v * v / (2.0 * a)
    if distance_mm <= ramp_mm:
        return math.sqrt(2.0 * distance_mm / a)
    return v / a + (distance_mm - ramp_mm) / v


def _clean(points) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for p in points:
        if not out or math.hypot(p[0] - out[-1][0], p[1] - out[-1][1]) > 1e-6:
            out.append((float(p[0]), float(p[1])))
    return out


def blended_path(points, lim: Limits, max_cut_mm: float = math.inf,
                 wheel_mm_s: float | None = None, wheelbase_mm: float = 0.0) -> list[tuple[float, float, float]]:
    """The polyline with arcs at its corners: [(length mm, speed cap mm/s, bend rad), ...]
    in order (bend 0 on the straights; signed, left turns positive).

    `max_cut_mm` bounds how far an arc may pass inside its corner (the arc's midpoint is
    R·(1/cos(bend/2) − 1) from the corner), for a path that must stay near the polyline it
    was found as. `wheel_mm_s` (with `wheelbase_mm`) caps the outer wheel on an arc:
    v·(1 + wheelbase/(2R)) ≤ wheel_mm_s."""
    pts = _clean(points)
    n = len(pts) - 1  # segments
    if n < 1:
        return []
    seg_len = [math.hypot(pts[k + 1][0] - pts[k][0], pts[k + 1][1] - pts[k][1]) for k in range(n)]
    seg_th = [math.atan2(pts[k + 1][1] - pts[k][1], pts[k + 1][0] - pts[k][0]) for k in range(n)]
    vmax, acc, wmax = lim.speed_mm_s, lim.accel_mm_s2, lim.turn_rate_rad_s
    share = [seg_len[k] / 2.0 if 0 < k < n - 1 else seg_len[k] for k in range(n)]
    trimmed = list(seg_len)
    arcs: list[tuple[float, float, float] | None] = [None] * n  # the arc after segment k
    for k in range(n - 1):
        signed = wrap(seg_th[k + 1] - seg_th[k])
        bend = abs(signed)
        if bend < 1e-9:
            continue
        if bend >= math.pi - 1e-9:
            tangent = radius = 0.0  # a reversal: stop and turn in place (profile_s charges it)
        else:
            tangent = min(share[k], share[k + 1])
            if math.isfinite(max_cut_mm):
                # tangent length T = R·tan(bend/2); cut = R·(1/cos(bend/2) − 1)
                tangent = min(tangent, max_cut_mm * math.tan(bend / 2.0) / (1.0 / math.cos(bend / 2.0) - 1.0))
            radius = tangent / math.tan(bend / 2.0)
        trimmed[k] -= tangent
        trimmed[k + 1] -= tangent
        cap = min(vmax, wmax * radius, math.sqrt(acc * radius))
        if wheel_mm_s is not None and radius > 0:
            cap = min(cap, wheel_mm_s / (1.0 + wheelbase_mm / (2.0 * radius)))
        arcs[k] = (radius * bend, cap, signed)
    out = []
    for k in range(n):
        if trimmed[k] > 1e-9:
            out.append((trimmed[k], vmax, 0.0))
        if arcs[k] is not None:
            out.append(arcs[k])
    return out


def speed_profile(elements, lim: Limits) -> tuple[np.ndarray, np.ndarray, float]:
    """The fastest rest-to-rest speeds over [(length, speed cap, bend), ...] at the
    acceleration limit: (step lengths ds, speeds at the len(ds)+1 nodes between the steps,
    seconds of turning in place for reversals). Steps are at most STEP_MM long and never
    cross an element's end."""
    acc = lim.accel_mm_s2
    lengths, caps = [], []
    extra = 0.0
    for length, cap, bend in elements:
        if length <= 1e-9:
            if bend != 0:
                extra += turn_s(bend, lim)
                lengths.append(0.0)
                caps.append(0.0)
            continue
        k = max(1, int(math.ceil(length / STEP_MM)))
        lengths.extend([length / k] * k)
        caps.extend([cap] * k)
    ds = np.array(lengths)
    if not lengths:
        return ds, np.zeros(1), extra
    cap = np.array(caps)
    # speed at the n+1 nodes between steps: each step's cap applies at both its nodes
    node_cap = np.full(len(ds) + 1, np.inf)
    node_cap[:-1] = np.minimum(node_cap[:-1], cap)
    node_cap[1:] = np.minimum(node_cap[1:], cap)
    node_cap[0] = node_cap[-1] = 0.0
    v = node_cap.copy()
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * acc * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * acc * ds[i]))
    return ds, v, extra


def step_times(ds: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Seconds per step under constant acceleration between its two node speeds."""
    vs = v[:-1] + v[1:]
    out = np.zeros(len(ds))
    moving = ds > 0
    out[moving] = 2.0 * ds[moving] / vs[moving]
    return out


def profile_s(elements, lim: Limits) -> float:
    """Rest-to-rest time over [(length, speed cap, bend), ...] at the acceleration limit.
    An element of zero length with a bend (a reversal) is a stop with a turn in place."""
    ds, v, extra = speed_profile(elements, lim)
    return extra + float(np.sum(step_times(ds, v)))


def fastest_s(points, th_start: float, th_end: float, lim: Limits) -> float:
    """The least time from rest at points[0] (heading th_start) to rest at points[-1]
    (heading th_end) along the polyline `points`, as the module docstring describes."""
    pts = _clean(points)
    if len(pts) < 2:
        return turn_s(wrap(th_end - th_start), lim)
    drive = profile_s(blended_path(pts, lim), lim)
    first = math.atan2(pts[1][1] - pts[0][1], pts[1][0] - pts[0][0])
    last = math.atan2(pts[-1][1] - pts[-2][1], pts[-1][0] - pts[-2][0])
    best = math.inf
    for facing in (0.0, math.pi):  # forwards, backwards
        t = turn_s(wrap(first + facing - th_start), lim) + drive + turn_s(wrap(th_end - last - facing), lim)
        best = min(best, t)
    return best


def polyline_of(pieces: list[Piece]) -> list[tuple[float, float]]:
    """The points a planned move passes (its lines' ends), for fastest_s."""
    pts: list[tuple[float, float]] = []
    for p in pieces:
        if p.kind != "line":
            continue
        if not pts:
            pts.append((p.x0, p.y0))
        pts.append((p.x1, p.y1))
    return pts
