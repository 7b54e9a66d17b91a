"""Independent checker of routes: it shares no collision code with the router.

1. Plan timing: every pair of AGVs, positions linearly interpolated between waypoints on a
   time grid four times finer than the routes' grid (static between legs), minimum
   centre distance against footprint + safety margin.
2. Limits: speed between consecutive waypoints, floor bounds; on curves the sideways
   acceleration v·ω (the vessel's spill limit, the plant's acceleration limit) and the
   outer wheel's speed |v| + |ω|·wheelbase/2 (at most what a straight drive or a turn in
   place at the plant's limits asks of it).
2b. The plant: every move's footprint (the Create's circle, swept at four points per
   waypoint step, so along the curve the waypoints trace) clear of the obstacles and of
   every station's end stop, and its centre out of every dock lane beyond the mouth
   (only docking and undocking drive there; a move may start or end in one lane, as a
   resumed run's way out does, and come no closer to an obstacle than it is at its ends).
3. Dependency graph: events "AGV reaches point k"; acyclic (Kahn's algorithm).
4. Delay robustness: random executions that respect only the dependency graph (any AGV
   may pause anywhere for any time), with the exact distance between the segments the
   AGVs sweep in each step; reports the minimum and any deadlock.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..model.create import WHEELBASE_MM
from ..model.plant import CREATE_RADIUS_MM, Plant
from .route import Routes

SWEEP_PER_STEP = 4  # footprint positions per waypoint step in the sweep against the plant
LANE_SLACK_MM = 20.0  # how far past its mouth pose a move's centre may be (tracking)


@dataclass
class CheckResult:
    ok: bool
    min_separation_mm: float
    required_mm: float
    violations: list[str] = field(default_factory=list)
    acyclic: bool = True
    dependencies: int = 0
    robust_trials: int = 0
    robust_min_separation_mm: float = math.inf
    max_speed_mm_s: float = 0.0


def _timeline(route, t_end: float):
    """(times, xy) of one AGV over its whole plan, holding still between legs."""
    ts, xs, ys = [0.0], [route.start[0]], [route.start[1]]
    for leg in route.legs:
        for w in leg.waypoints:
            ts.append(w[3])
            xs.append(w[0])
            ys.append(w[1])
    ts.append(max(t_end, ts[-1]))
    xs.append(xs[-1])
    ys.append(ys[-1])
    t = np.array(ts)
    # np.interp needs non-decreasing times; equal times are fine (a step at that instant).
    return t, np.array(xs), np.array(ys)


def check(routes: Routes, plant: Plant, trials: int = 3, seed: int = 1) -> CheckResult:
    lim = plant.limits
    required = lim.footprint_mm + lim.safety_margin_mm
    names = list(routes.agvs)
    res = CheckResult(True, math.inf, required)
    t_end = max([l.end for r in routes.agvs.values() for l in r.legs] + [0.0]) + 1.0
    grid = np.arange(0.0, t_end + 1e-9, routes.dt / 4)
    pos = {}
    for a in names:
        t, x, y = _timeline(routes.agvs[a], t_end)
        if np.any(np.diff(t) < -1e-9):
            res.violations.append(f"{a}: waypoint times go backwards")
        pos[a] = (np.interp(grid, t, x), np.interp(grid, t, y))
        # Speed between waypoints.
        dt = np.diff(t)
        dd = np.hypot(np.diff(x), np.diff(y))
        moving = dt > 1e-9
        if np.any(moving):
            vmax = float(np.max(dd[moving] / dt[moving]))
            res.max_speed_mm_s = max(res.max_speed_mm_s, vmax)
            if vmax > lim.speed_mm_s * 1.02 + 1.0:
                res.violations.append(f"{a}: speed {vmax:.0f} mm/s exceeds the limit {lim.speed_mm_s:.0f}")
        _check_curvature(a, t, x, y, routes.agvs[a], lim, res)
        if np.any(dd[~moving] > 1e-6):
            res.violations.append(f"{a}: jumps {float(np.max(dd[~moving])):.0f} mm in no time")
        # The centre stays on the floor (a docked footprint may overhang a lane's end).
        x0, x1, y0, y1 = plant.floor
        if np.any(x < x0 - 1) or np.any(x > x1 + 1) or np.any(y < y0 - 1) or np.any(y > y1 + 1):
            res.violations.append(f"{a}: leaves the floor")
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            d = np.hypot(pos[a][0] - pos[b][0], pos[a][1] - pos[b][1])
            k = int(np.argmin(d))
            res.min_separation_mm = min(res.min_separation_mm, float(d[k]))
            if d[k] < required - 1e-6:
                res.violations.append(f"{a} and {b} are {d[k]:.0f} mm apart at t = {grid[k]:.2f} s (need {required:.0f})")
    _sweep_plant(routes, plant, res)
    _check_graph(routes, res)
    if res.acyclic and trials:
        _robustness(routes, res, required, trials, seed)
    res.ok = not res.violations
    return res


def _headings(route) -> np.ndarray:
    """Headings along _timeline's rows (the start pose's, the waypoints', the last again)."""
    hs = [route.start[2]] + [w[2] for leg in route.legs for w in leg.waypoints]
    return np.array(hs + [hs[-1]])


def _check_curvature(a, t, x, y, route, lim, res: CheckResult) -> None:
    dt = np.diff(t)
    moving = dt > 1e-9
    if not np.any(moving):
        return
    dth = np.diff(_headings(route))
    dth = np.arctan2(np.sin(dth), np.cos(dth))
    v = np.hypot(np.diff(x), np.diff(y))[moving] / dt[moving]
    w = np.abs(dth[moving]) / dt[moving]
    sideways = v * w
    k = int(np.argmax(sideways))
    if sideways[k] > lim.accel_mm_s2 * 1.05 + 1.0:
        res.violations.append(f"{a}: {sideways[k]:.0f} mm/s² sideways at t = {t[:-1][moving][k]:.2f} s "
                              f"(v {v[k]:.0f} mm/s, ω {w[k]:.2f} rad/s) exceeds the limit {lim.accel_mm_s2:.0f}")
    half = max(WHEELBASE_MM.values()) / 2.0
    wheel = v + w * half
    allowed = max(lim.speed_mm_s, lim.turn_rate_rad_s * half)
    k = int(np.argmax(wheel))
    if wheel[k] > allowed * 1.02 + 1.0:
        res.violations.append(f"{a}: outer wheel at {wheel[k]:.0f} mm/s at t = {t[:-1][moving][k]:.2f} s "
                              f"exceeds {allowed:.0f}")


def _sweep_plant(routes: Routes, plant: Plant, res: CheckResult) -> None:
    R = CREATE_RADIUS_MM
    f = np.arange(SWEEP_PER_STEP) / SWEEP_PER_STEP
    obstacles = np.array(plant.obstacles, float).reshape(-1, 4)
    for a, route in routes.agvs.items():
        for leg in route.legs:
            w = np.asarray(leg.waypoints, float)
            if leg.kind != "move" or len(w) < 2:
                continue
            # waiting and turning in place sweep nothing new: the distinct positions only
            moved = np.ones(len(w), bool)
            moved[1:] = np.hypot(np.diff(w[:, 0]), np.diff(w[:, 1])) > 1e-6
            w = w[moved]
            if len(w) < 2:
                continue
            x = np.append((w[:-1, 0, None] + np.diff(w[:, 0])[:, None] * f).ravel(), w[-1, 0])
            y = np.append((w[:-1, 1, None] + np.diff(w[:, 1])[:, None] * f).ravel(), w[-1, 1])
            t = np.append((w[:-1, 3, None] + np.diff(w[:, 3])[:, None] * f).ravel(), w[-1, 3])
            where = f"{a}: the move of {leg.task}"
            if obstacles.size:
                ox0, ox1, oy0, oy1 = (obstacles[:, c, None] for c in range(4))
                d = np.hypot(np.maximum(0, np.maximum(ox0 - x, x - ox1)), np.maximum(0, np.maximum(oy0 - y, y - oy1)))
                # where it stands at its ends is given (a resumed run starts where the AGV is)
                bad = np.flatnonzero(d.min(axis=1) < np.minimum(R, np.minimum(d[:, 0], d[:, -1])) - 1.0)
                if bad.size:
                    n = int(bad[0])
                    k = int(np.argmin(d[n]))
                    res.violations.append(f"{where} comes {d[n, k]:.0f} mm from obstacle {n + 1} at t = {t[k]:.2f} s "
                                          f"(its footprint needs {R:.0f})")
            for name, st in plant.stations.items():
                ap = st.approach
                c, s_ = math.cos(ap.theta), math.sin(ap.theta)
                along = (x - ap.x) * c + (y - ap.y) * s_
                across = -(x - ap.x) * s_ + (y - ap.y) * c
                in_lane = (along > LANE_SLACK_MM) & (along < st.lane_mm + R) & (np.abs(across) < st.tape_offset_mm)
                if in_lane[0] or in_lane[-1]:
                    continue  # it starts or ends in this lane
                (ex0, ey0), (ex1, ey1) = st.end_stop
                d_stop = _pt_seg_dist(x, y, ex0, ey0, ex1, ey1)
                if np.any(in_lane) or np.any(d_stop < R - 1.0):
                    k = int(np.argmax(in_lane)) if np.any(in_lane) else int(np.argmin(d_stop))
                    res.violations.append(f"{where} drives into the lane of station {name} at t = {t[k]:.2f} s "
                                          f"(only docking may)")


def _pt_seg_dist(x, y, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    u = np.clip(((x - ax) * dx + (y - ay) * dy) / L2, 0.0, 1.0) if L2 > 0 else 0.0
    return np.hypot(x - ax - u * dx, y - ay - u * dy)


# --- dependency graph ----------------------------------------------------------------

def _points(route):
    """Distinct consecutive points of a route: (xy list, index of (leg, waypoint) -> point)."""
    pts = [(route.start[0], route.start[1])]
    where = {}
    for leg in route.legs:
        for wi, w in enumerate(leg.waypoints):
            if math.hypot(w[0] - pts[-1][0], w[1] - pts[-1][1]) > 1e-6:
                pts.append((w[0], w[1]))
            where[(leg.index, wi)] = len(pts) - 1
    return pts, where


def _gates(routes: Routes):
    """For each AGV: {point index it may not leave: [(other AGV, point it must reach)]}."""
    pts, where = {}, {}
    for a, r in routes.agvs.items():
        pts[a], where[a] = _points(r)
    gates = {a: {} for a in routes.agvs}
    for a, r in routes.agvs.items():
        for leg in r.legs:
            for dep in leg.deps:
                here = where[a][(leg.index, dep.waypoint)]
                target = where[dep.agv][(dep.leg, dep.reached)]
                gates[a].setdefault(here, []).append((dep.agv, target))
    return pts, gates


def _check_graph(routes: Routes, res: CheckResult) -> None:
    pts, gates = _gates(routes)
    res.dependencies = sum(len(v) for g in gates.values() for v in g.values())
    # Nodes: (agv, point). Edges: (agv, k) -> (agv, k+1); (other, target) -> (agv, here+1).
    indeg = {}
    out = {}
    for a, p in pts.items():
        for k in range(len(p)):
            indeg.setdefault((a, k), 0)
            if k + 1 < len(p):
                out.setdefault((a, k), []).append((a, k + 1))
                indeg[(a, k + 1)] = indeg.get((a, k + 1), 0) + 1
    for a, g in gates.items():
        for here, conds in g.items():
            for other, target in conds:
                node = (a, here + 1)
                if node not in indeg:
                    continue
                out.setdefault((other, target), []).append(node)
                indeg[node] += 1
    q = deque(n for n, d in indeg.items() if d == 0)
    seen = 0
    while q:
        n = q.popleft()
        seen += 1
        for m in out.get(n, ()):
            indeg[m] -= 1
            if indeg[m] == 0:
                q.append(m)
    if seen != len(indeg):
        res.acyclic = False
        res.violations.append(f"the dependency graph has a cycle ({len(indeg) - seen} events can never happen)")


def _seg_dist(p1, p2, q1, q2) -> float:
    """Exact minimum distance between segments p1p2 and q1q2 (2-D)."""
    def pt_seg(p, a, b):
        ax, ay, bx, by = a[0], a[1], b[0], b[1]
        dx, dy = bx - ax, by - ay
        L2 = dx * dx + dy * dy
        t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / L2))
        return math.hypot(p[0] - ax - t * dx, p[1] - ay - t * dy)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    d1, d2 = cross(q1, q2, p1), cross(q1, q2, p2)
    d3, d4 = cross(p1, p2, q1), cross(p1, p2, q2)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 != d2 and d3 != d4:
        return 0.0
    return min(pt_seg(p1, q1, q2), pt_seg(p2, q1, q2), pt_seg(q1, p1, p2), pt_seg(q2, p1, p2))


def _robustness(routes: Routes, res: CheckResult, required: float, trials: int, seed: int) -> None:
    pts, gates = _gates(routes)
    names = list(pts)
    rng = random.Random(seed)
    worst = math.inf
    for trial in range(trials):
        at = {a: 0 for a in names}
        p_move = {a: rng.uniform(0.3, 1.0) for a in names}  # each AGV its own slowness
        steps = 0
        limit = 20 * sum(len(p) for p in pts.values()) + 100
        while any(at[a] < len(pts[a]) - 1 for a in names):
            steps += 1
            if steps > limit:
                res.violations.append("delay test: execution did not finish")
                return
            ready = [a for a in names if at[a] < len(pts[a]) - 1
                     and all(at[o] >= t for o, t in gates[a].get(at[a], ()))]
            if not ready:
                stuck = ", ".join(f"{a}@{at[a]}" for a in names if at[a] < len(pts[a]) - 1)
                res.violations.append(f"delay test: deadlock ({stuck})")
                return
            movers = [a for a in ready if rng.random() < p_move[a]] or [rng.choice(ready)]
            seg = {}
            for a in names:
                p = pts[a][at[a]]
                q = pts[a][at[a] + 1] if a in movers else p
                seg[a] = (p, q)
            for i, a in enumerate(names):
                pa = seg[a]
                for b in names[i + 1:]:
                    pb = seg[b]
                    # Cheap reject before the exact segment distance.
                    if abs(pa[0][0] - pb[0][0]) > required + 100 or abs(pa[0][1] - pb[0][1]) > required + 100:
                        continue
                    d = _seg_dist(pa[0], pa[1], pb[0], pb[1])
                    if d < worst:
                        worst = d
                    if d < required - 1e-6:
                        res.violations.append(f"delay test {trial + 1}: {a} and {b} come {d:.0f} mm close "
                                              f"(points {at[a]} and {at[b]})")
                        res.robust_min_separation_mm = worst
                        return
            for a in movers:
                at[a] += 1
        res.robust_trials += 1
    res.robust_min_separation_mm = worst
