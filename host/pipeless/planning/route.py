"""The router: collision-free timed trajectories for all AGVs, plus the action dependency
graph that lets execution follow events instead of the clock.

Method: prioritized planning with safe-interval path planning (SIPP) in continuous space
on one global time grid (travel.DT).
* The schedule fixes everything but the transits: where each AGV is docked, docking,
  undocking or parked, and when.  Those fixed parts are known for every AGV up front.
  AGVs the schedule does not use stand still at their start poses.
* Transits are planned one at a time.  Priority: by scheduled start, except that a
  transit into a station comes after the transit that leaves it (hand-over, relaxed along
  chains).  A transit not planned yet is assumed to follow its *nominal* trajectory (leave
  at once, wait half-way, arrive at the end of its window).
* A transit's geometric path comes from the roadmap (A*, shortcut, straight lane entry),
  around AGVs that stand still for STAND_S or more in the window.  Its *timing* is found by
  SIPP over stop points along that path (piece ends and points every STOP_MM): from a
  stop, the AGV may wait while the stop is safe and then drive to a later stop on the same
  straight (one ramp profile) or through one turn in place.  Turning takes time (turn-rate
  and angular-acceleration limited); the 2015 plant-wide pause is gone.
* If no timing exists: let an overlapping lower-priority transit go first (priority swap),
  then ignore the nominal guesses, then detour around every place other AGVs visit, then
  ignore standing AGVs.  What still fails is reported in Routes.failures (and
  plan.make_plan re-schedules with more room).
* Separation on the grid: |p - q| ≥ footprint + margin + 2·(both AGVs' per-step motion),
  so that points the AGVs hold at the same time are never closer than footprint + margin.
  That is what makes the dependency graph below delay-robust.
Dependency graph: every AGV's whole timeline as a chain of grid positions (equal
consecutive positions merged).  An AGV holds chain point i from leaving point i-1 until
reaching point i+1; for every pair of conflicting holds of two AGVs (closer than
footprint + margin + step lengths), which by construction never overlap in plan time, the
later AGV may not leave the point before its hold until the earlier has moved on.
Transitively implied edges are dropped.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .motion import Piece, line, wrap
from .plant import Plant, Pose
from .roadmap import NoPath, place_pose
from .schedule import Schedule
from .travel import DT, TravelModel, param, ticks, transit_pieces

STOP_MM = 250.0
MAX_EXPANSIONS = 400  # SIPP states per search before giving up
STAND_S = 3.0  # an AGV standing this long in a transit window is routed around


class RouteError(RuntimeError):
    pass


@dataclass
class Dependency:
    waypoint: int  # this AGV must not leave this waypoint of its leg (0: not start it) ...
    agv: str       # ... until this AGV ...
    leg: int       # ... has reached waypoint `reached` of its leg `leg`
    reached: int


@dataclass
class Leg:
    index: int
    kind: str  # move | dock | undock
    task: str
    station: str | None
    waypoints: list[list[float]]  # [x, y, heading, t, v, w]
    deps: list[Dependency] = field(default_factory=list)

    @property
    def start(self) -> float:
        return self.waypoints[0][3]

    @property
    def end(self) -> float:
        return self.waypoints[-1][3]


@dataclass
class AgvRoute:
    name: str
    start: list[float]  # [x, y, heading] at t = 0
    legs: list[Leg]


@dataclass
class Routes:
    agvs: dict[str, AgvRoute]
    dt: float
    separation_mm: float
    footprint_mm: float
    horizon: float
    router_ms: float
    groups: list[dict]
    failures: list[str] = field(default_factory=list)

    @property
    def router_ms_max_group(self) -> float:
        return max((g["ms"] for g in self.groups), default=0.0)

    def to_dict(self) -> dict:
        d = asdict(self)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Routes":
        agvs = {}
        for name, r in d["agvs"].items():
            legs = [Leg(l["index"], l["kind"], l["task"], l["station"], l["waypoints"],
                        [Dependency(**x) for x in l["deps"]]) for l in r["legs"]]
            agvs[name] = AgvRoute(r["name"], r["start"], legs)
        return cls(agvs, d["dt"], d["separation_mm"], d["footprint_mm"], d["horizon"], d["router_ms"], d["groups"],
                   d.get("failures", []))


# --- per-AGV timeline on the grid --------------------------------------------------------

@dataclass
class _Seg:
    kind: str  # static | dock | undock | transit
    k0: int
    k1: int
    task: str = ""
    station: str | None = None
    a: str = ""  # transit from place
    b: str = ""  # transit to place


class _Track:
    """Known poses of one AGV on the grid: x, y, heading, v, w; NaN x = unknown."""

    def __init__(self, n: int):
        self.x = np.full(n, np.nan)
        self.y = np.full(n, np.nan)
        self.h = np.zeros(n)
        self.v = np.zeros(n)
        self.w = np.zeros(n)

    def put(self, k0, xs, ys, hs, vs, ws):
        k1 = k0 + len(xs)
        self.x[k0:k1], self.y[k0:k1], self.h[k0:k1], self.v[k0:k1], self.w[k0:k1] = xs, ys, hs, vs, ws

    def static(self, k0, k1, pose: Pose):
        self.x[k0:k1], self.y[k0:k1], self.h[k0:k1] = pose.x, pose.y, pose.theta
        self.v[k0:k1] = 0
        self.w[k0:k1] = 0


def _timeline(sched: Schedule, plant: Plant, agv: str) -> list[_Seg]:
    segs = []
    for t in sched.of_agv(agv):
        k0, k1 = int(round(t.start / DT)), int(round(t.end / DT))
        det = t.detail
        if t.kind == "harden":
            continue
        if t.kind == "travel":
            if det.get("undock"):
                segs.append(_Seg("undock", k0, k1, t.id, det["from"]))
            elif det.get("dock"):
                segs.append(_Seg("dock", k0, k1, t.id, det["to"]))
            elif k1 > k0:
                segs.append(_Seg("transit", k0, k1, t.id, a=det["from"], b=det["to"]))
            continue
        kd, ku = ticks(det.get("dock_s", 0)), ticks(det.get("undock_s", 0))
        if kd:
            segs.append(_Seg("dock", k0, k0 + kd, t.id, t.station))
        if ku:
            segs.append(_Seg("undock", k1 - ku, k1, t.id, t.station))
    segs.sort(key=lambda s: (s.k0, s.k1))
    return segs


def _render_lane(tr: _Track, seg: _Seg, plant: Plant, inward: bool):
    st = plant.stations[seg.station]
    a, d = st.approach, st.docked_pose
    n = seg.k1 - seg.k0
    f = np.arange(n + 1) / max(1, n)
    if not inward:
        f = 1 - f
    speed = st.lane_mm / max(DT, n * DT)
    xs, ys = a.x + (d.x - a.x) * f, a.y + (d.y - a.y) * f
    v = np.full(n + 1, speed if inward else -speed)
    v[-1] = 0.0
    tr.put(seg.k0, xs, ys, np.full(n + 1, a.theta), v, np.zeros(n + 1))


# --- SIPP timing along a fixed path ------------------------------------------------------

@dataclass
class _Move:
    i: int
    j: int
    rel: np.ndarray  # (n+1, 5): x, y, heading, v, w at r*DT

    def __post_init__(self):
        self.step = _steps(self.rel[:, 0], self.rel[:, 1])


def _moves(pieces: list[Piece], plant: Plant):
    """Stop points and the moves between them."""
    lim = plant.limits
    stops = [(pieces[0].x0, pieces[0].y0, pieces[0].th)]
    moves: list[_Move] = []
    for p in pieces:
        base = len(stops) - 1
        if p.kind == "turn":
            stops.append((p.x0, p.y0, p.th1))
            moves.append(_Move(base, base + 1, p.sample(DT)))
            continue
        L = p.ramp.dist
        k = max(1, int(math.ceil(L / STOP_MM)))
        marks = [L * q / k for q in range(k + 1)]
        for q in range(1, k + 1):
            f = marks[q] / L
            stops.append((p.x0 + (p.x1 - p.x0) * f, p.y0 + (p.y1 - p.y0) * f, p.th))
        for q0 in range(k):
            # Short hops to stop and wait, longer ones to drive through at speed.
            targets = sorted({q for q in (q0 + 1, q0 + 2, q0 + 4, k) if q0 < q <= k})
            for q1 in targets:
                f0, f1 = marks[q0] / L, marks[q1] / L
                sub = line(p.x0 + (p.x1 - p.x0) * f0, p.y0 + (p.y1 - p.y0) * f0, p.x0 + (p.x1 - p.x0) * f1,
                           p.y0 + (p.y1 - p.y0) * f1, lim.speed_mm_s, lim.accel_mm_s2, heading=p.th)
                moves.append(_Move(base + q0, base + q1, sub.sample(DT)))
    return stops, moves


def _steps(x, y):
    """Per grid time: the larger of the moves to the previous and to the next sample."""
    dx = np.hypot(np.diff(x), np.diff(y))
    dx = np.nan_to_num(dx, nan=0.0)
    s = np.zeros(len(x))
    s[1:] = dx
    s[:-1] = np.maximum(s[:-1], dx)
    return s


def _intervals(ok: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True as [lo, hi] inclusive."""
    out = []
    k, n = 0, len(ok)
    idx = np.flatnonzero(np.diff(np.concatenate(([0], ok.astype(np.int8), [0]))))
    for a, b in zip(idx[::2], idx[1::2]):
        out.append((int(a), int(b) - 1))
    return out


def _sipp(stops, moves, ox, oy, ostep, sep, deadline):
    """Earliest timing that reaches the last stop by `deadline` (relative steps) and can
    wait there until the deadline. ox, oy, ostep: (agents, deadline+1) on the window."""
    T = deadline + 1
    finite = ~np.isnan(ox)
    oxf, oyf = np.nan_to_num(ox, nan=1e9), np.nan_to_num(oy, nan=1e9)

    def static_ok(x, y):
        if ox.shape[0] == 0:
            return np.ones(T, bool)
        d = np.hypot(oxf - x, oyf - y)
        return ~np.any(finite & (d < sep + 2.0 * ostep + 1.0), axis=0)

    ivs = []
    okmaps = []
    for (x, y, _) in stops:
        ok = static_ok(x, y)
        okmaps.append(ok)
        ivs.append(_intervals(ok))
    ivarr = [(np.array([a for a, _ in iv], dtype=np.int64), np.array([b for _, b in iv], dtype=np.int64)) for iv in ivs]
    out_moves: dict[int, list[_Move]] = {}
    for mv in moves:
        out_moves.setdefault(mv.i, []).append(mv)
    if not okmaps[0][0]:
        return None
    goal = len(stops) - 1

    def iv_of(s, k):
        for n_, (lo, hi) in enumerate(ivs[s]):
            if lo <= k <= hi:
                return n_
        return None

    near_cache: dict[int, np.ndarray] = {}

    def near_agents(mv):
        """Other AGVs that come anywhere near this move's bounding box in the window."""
        key = id(mv)
        if key not in near_cache:
            x0, x1 = mv.rel[:, 0].min(), mv.rel[:, 0].max()
            y0, y1 = mv.rel[:, 1].min(), mv.rel[:, 1].max()
            dx = np.maximum(0, np.maximum(x0 - oxf, oxf - x1))
            dy = np.maximum(0, np.maximum(y0 - oyf, oyf - y1))
            d = np.hypot(dx, dy)
            hit = np.any(finite & (d < sep + 2.0 * (ostep + 25.0) + 1.0), axis=1) if ox.shape[0] else np.zeros(0, bool)
            near_cache[key] = np.flatnonzero(hit)
        return near_cache[key]

    start = (0, iv_of(0, 0))
    best = {start: 0}
    parent = {start: None}
    heap = [(0, start)]
    expansions = 0
    while heap:
        expansions += 1
        if expansions > MAX_EXPANSIONS:
            return None
        arr, state = heapq.heappop(heap)
        if arr > best.get(state, 1 << 30):
            continue
        s, ivn = state
        lo, hi = ivs[s][ivn]
        if s == goal and hi >= deadline:
            path = []
            cur = state
            while parent[cur] is not None:
                prev, mv, td = parent[cur]
                path.append((mv, td))
                cur = prev
            return path[::-1]
        for mv in out_moves.get(s, ()):
            n = len(mv.rel) - 1
            last_td = min(hi, deadline - n)
            if last_td < arr:
                continue
            tds = np.arange(arr, last_td + 1)
            qx, qy, qstep = mv.rel[:, 0], mv.rel[:, 1], mv.step
            rel_ag = near_agents(mv)
            if rel_ag.size:
                K = tds[:, None] + np.arange(n + 1)[None, :]  # (D, n+1)
                px, py, ps, pf = oxf[rel_ag][:, K], oyf[rel_ag][:, K], ostep[rel_ag][:, K], finite[rel_ag][:, K]
                d = np.hypot(px - qx[None, None, :], py - qy[None, None, :])
                bad = np.any(pf & (d < sep + 2.0 * (ps + qstep[None, None, :]) + 1.0), axis=(0, 2))
                good = tds[~bad]
            else:
                good = tds
            if good.size == 0:
                continue
            ta_all = good + n
            lo_j, hi_j = ivarr[mv.j]
            if lo_j.size == 0:
                continue
            idx = np.searchsorted(lo_j, ta_all, side="right") - 1
            valid = (idx >= 0) & (ta_all <= hi_j[np.maximum(idx, 0)])
            uniq, first = np.unique(idx[valid], return_index=True)
            for jv, f in zip(uniq, first):
                ta = int(ta_all[valid][f])
                td = ta - n
                st2 = (mv.j, int(jv))
                if ta < best.get(st2, 1 << 30):
                    best[st2] = ta
                    parent[st2] = (state, mv, int(td))
                    heapq.heappush(heap, (ta, st2))
    return None


# --- the router --------------------------------------------------------------------------

def route(sched: Schedule, plant: Plant, tm: TravelModel | None = None) -> Routes:
    """Collision-free trajectories and dependency graph for every AGV of the schedule."""
    tm = tm or TravelModel(plant)
    lim = plant.limits
    sep = lim.footprint_mm + lim.safety_margin_mm
    clear = ticks(param(plant, "clear_s"))
    # AGVs the schedule does not use stand at their start poses all along: obstacles.
    names = list(sched.agvs) + [a.name for a in plant.agvs if a.name not in sched.agvs]
    timelines = {a: _timeline(sched, plant, a) for a in names}
    K = max([s.k1 for tl in timelines.values() for s in tl] + [0]) + ticks(5.0) + 1
    tracks = {a: _Track(K) for a in names}
    pose_now = {a: plant.start_pose(plant.agv(a)) for a in names}
    transits = []
    # Fixed parts: static stays, docking, undocking. A transit not planned yet is assumed
    # to follow its nominal trajectory (leave at once, no waiting; `tentative`).
    tentative = {a: np.zeros(K, bool) for a in names}
    for a in names:
        tr, pose, k = tracks[a], pose_now[a], 0
        for seg in timelines[a]:
            tr.static(k, seg.k0 + 1, pose)
            if seg.kind == "dock":
                _render_lane(tr, seg, plant, inward=True)
                pose = plant.stations[seg.station].docked_pose
            elif seg.kind == "undock":
                _render_lane(tr, seg, plant, inward=False)
                pose = plant.stations[seg.station].approach
            elif seg.kind == "transit":
                tr.static(seg.k0, seg.k1 + 1, pose)  # placeholder until the nominal pass
                tentative[a][seg.k0 + 1:seg.k1] = True
                pose = place_pose(plant, seg.b)
                tr.static(seg.k1, seg.k1 + 1, pose)
                transits.append((seg.k0, a, seg))
            k = seg.k1
        tr.static(k, K, pose)
    # Priority: by start, except that a transit into a station waits for the transit out
    # of it that hands the station over (the leaving AGV must get out of the way first).
    leaving: dict[str, list] = {}
    for item in transits:
        if item[2].a in plant.stations:
            leaving.setdefault(item[2].a, []).append(item)
    key = {id(seg): float(k0) for k0, _, seg in transits}
    for _ in range(6):  # relax along chains of hand-overs (cycles simply stop growing)
        changed = False
        for k0, a, seg in transits:
            for _, b, dep in leaving.get(seg.b, ()):
                if b != a and k0 <= dep.k0 <= seg.k1 and key[id(dep)] + 0.5 > key[id(seg)] and key[id(dep)] < seg.k1:
                    key[id(seg)] = key[id(dep)] + 0.5
                    changed = True
        if not changed:
            break

    def prio(item):
        return (key[id(item[2])], item[1])
    transits.sort(key=prio)
    # Nominal trajectories go around the AGVs standing where the transit begins.
    origin = {id(seg): {b: (float(tracks[b].x[seg.k0]), float(tracks[b].y[seg.k0])) for b in names} for k0, a, seg in transits}
    for k0, a, seg in transits:
        me = tracks[a]
        s0 = (me.x[seg.k0], me.y[seg.k0])
        g = place_pose(plant, seg.b)
        blk = []
        for b, (bx, by) in origin[id(seg)].items():
            if b != a:
                blk.append((bx, by, sep + 45.0))
        _render_nominal(me, seg, plant, tm, Pose(float(s0[0]), float(s0[1]), float(me.h[seg.k0])), blk)
    groups = _groups(transits)
    failures = []
    total_ms = 0.0
    group_ms = [0.0] * len(groups)
    gidx = {id(seg): g for g, members in enumerate(groups) for (_, _, seg) in members}
    done: set[int] = set()

    def plan(a, seg, modes):
        ok = _plan_transit(a, seg, tracks, tentative, plant, tm, sep, modes)
        if ok or modes[-1] == "free":
            tentative[a][seg.k0:seg.k1 + 1] = False
            done.add(id(seg))
        return ok

    for n, (k0, a, seg) in enumerate(transits):
        if id(seg) in done:
            continue
        t0 = time.perf_counter()
        ok = plan(a, seg, ("all",))
        if not ok:
            # Priority swap: let an overlapping later transit go first, then retry.
            for _, b, other in transits[n + 1:]:
                if other.k0 > seg.k1:
                    break
                if b != a and id(other) not in done and plan(b, other, ("all",)):
                    if plan(a, seg, ("all",)):
                        ok = True
                        break
        if not ok:
            ok = plan(a, seg, ("firm", "detour", "free"))
        ms = (time.perf_counter() - t0) * 1000
        total_ms += ms
        group_ms[gidx[id(seg)]] += ms
        if not ok:
            failures.append(f"{a} {seg.task}: no collision-free timing from {seg.a} to {seg.b} "
                            f"within its window {seg.k0 * DT:.1f}–{seg.k1 * DT:.1f} s")
    routes = _assemble(timelines, tracks, plant, names, K)
    routes.router_ms = total_ms
    routes.groups = [{"t0": round(m[0][2].k0 * DT, 2), "t1": round(max(s.k1 for _, _, s in m) * DT, 2),
                      "moves": [f"{a}:{s.task}" for _, a, s in m], "ms": round(ms, 2)}
                     for m, ms in zip(groups, group_ms)]
    routes.failures = failures
    t0 = time.perf_counter()
    _dependencies(routes, tracks, names, sep, K)
    routes.router_ms += (time.perf_counter() - t0) * 1000
    return routes


def _groups(transits):
    """Transits whose windows overlap in time, chained: the 2015 'groups' of movements."""
    groups, cur, end = [], [], -1
    for item in transits:
        seg = item[2]
        if cur and seg.k0 > end:
            groups.append(cur)
            cur = []
        cur.append(item)
        end = max(end, seg.k1) if len(cur) > 1 else seg.k1
    if cur:
        groups.append(cur)
    return groups


def _render_nominal(tr: _Track, seg, plant, tm, pose: Pose, blockers=()):
    """The transit as it would go alone: leave at once, wait (if the window is longer than
    the drive) WAIT_BEFORE_MM before the goal, outside the goal station's way, and arrive
    exactly at the end of the window."""
    pieces, rels, wait_after = [], [], -1
    for blk in (blockers, ()):
        try:
            pieces = transit_pieces(plant, tm.rm, seg.a, seg.b, blk)
        except NoPath:
            continue
        pieces, wait_after = _split_midway(pieces, plant)
        rels = [p.sample(DT) for p in pieces]
        if sum(len(r) - 1 for r in rels) <= seg.k1 - seg.k0:
            break  # fits the window
    total = sum(len(r) - 1 for r in rels)
    slack = max(0, seg.k1 - seg.k0 - total)
    k = seg.k0
    x, y, h = pose.x, pose.y, pose.theta
    if wait_after < 0:
        k = _hold(tr, k, slack, x, y, h)
    for i, rel in enumerate(rels):
        n = min(len(rel), seg.k1 - k + 1)
        if n <= 0:
            break
        tr.put(k, rel[:n, 0], rel[:n, 1], rel[:n, 2], rel[:n, 3], rel[:n, 4])
        k += n - 1
        x, y, h = rel[n - 1, 0], rel[n - 1, 1], rel[n - 1, 2]
        if i == wait_after:
            k = _hold(tr, k, slack, x, y, h)
        if k >= seg.k1:
            break
    tr.x[k:seg.k1 + 1], tr.y[k:seg.k1 + 1], tr.h[k:seg.k1 + 1] = x, y, h
    tr.v[k:seg.k1 + 1], tr.w[k:seg.k1 + 1] = 0, 0


def _standing(xs, ys, min_len: int) -> list[tuple[float, float]]:
    """Positions held unchanged for at least min_len grid steps (or the whole window)."""
    ok = np.isfinite(xs)
    same = np.zeros(len(xs), bool)
    same[1:] = ok[1:] & ok[:-1] & (np.abs(np.diff(xs)) < 0.5) & (np.abs(np.diff(ys)) < 0.5)
    out = []
    k, n = 0, len(xs)
    while k < n:
        if not ok[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and same[j + 1]:
            j += 1
        if j - k >= min(min_len, n - 1):
            out.append((float(xs[k]), float(ys[k])))
        k = j + 1
    return out


def _split_midway(pieces, plant):
    """Split the line holding the path's middle (by length) there; (pieces, index of the
    piece after which to wait), -1 for 'wait at the start'."""
    lines = [p for p in pieces if p.kind == "line"]
    total = sum(p.ramp.dist for p in lines)
    if total < 1.0:
        return pieces, -1
    half, acc = total / 2, 0.0
    lim = plant.limits
    for i, p in enumerate(pieces):
        if p.kind != "line":
            continue
        if acc + p.ramp.dist >= half:
            f = (half - acc) / p.ramp.dist
            mx, my = p.x0 + (p.x1 - p.x0) * f, p.y0 + (p.y1 - p.y0) * f
            a = line(p.x0, p.y0, mx, my, lim.speed_mm_s, lim.accel_mm_s2, heading=p.th)
            b = line(mx, my, p.x1, p.y1, lim.speed_mm_s, lim.accel_mm_s2, heading=p.th)
            return pieces[:i] + [a, b] + pieces[i + 1:], i
        acc += p.ramp.dist
    return pieces, -1


def _hold(tr, k, n, x, y, h) -> int:
    tr.x[k:k + n + 1], tr.y[k:k + n + 1], tr.h[k:k + n + 1], tr.v[k:k + n + 1], tr.w[k:k + n + 1] = x, y, h, 0, 0
    return k + n


def _plan_transit(a, seg, tracks, tentative, plant, tm, sep, modes) -> bool:
    k0, k1 = seg.k0, seg.k1
    others = [b for b in tracks if b != a]
    sl = slice(k0, k1 + 1)
    W = k1 - k0 + 1
    ox = np.array([tracks[b].x[sl] for b in others]).reshape(len(others), W)
    oy = np.array([tracks[b].y[sl] for b in others]).reshape(len(others), W)
    ostep = np.array([_steps(tracks[b].x[max(0, k0 - 1):k1 + 2], tracks[b].y[max(0, k0 - 1):k1 + 2])[(1 if k0 > 0 else 0):][:W]
                      for b in others]).reshape(len(others), W)
    tent = np.array([tentative[b][sl] for b in others]).reshape(len(others), W)
    # AGVs that stand still through the whole window are obstacles for the path itself.
    # So are AGVs that stand (parked, waiting) for STAND_S somewhere in the window.
    ox_firm = np.where(tent, np.nan, ox)

    def standing(oxx):
        out = []
        for n in range(len(others)):
            for (bx, by) in _standing(oxx[n], oy[n], ticks(STAND_S)):
                out.append((bx, by, sep + 45.0))
        return out
    blockers = standing(ox)
    # Once the nominal guesses are ignored, so are the places where those guesses wait:
    # a later transit's nominal half-way wait must not close the corridor for this path.
    blockers_firm = standing(ox_firm)
    me = tracks[a]
    start_pose = Pose(float(me.x[k0]), float(me.y[k0]), float(me.h[k0]))
    # 1: around everything known, including the nominal moves of later transits;
    # 2: only around what is firm (later transits will plan around this one);
    # 3: the same on the path that ignores standing AGVs.
    table = {"all": ("stand", ox), "firm": ("stand_firm", ox_firm), "free": ("none", ox_firm), "detour": ("every", ox_firm)}
    for kind, oxx in (table[m] for m in modes):
        if kind == "every":
            # Around every place another AGV is at (sampled each second) in the window.
            blk = list(blockers_firm)
            for n in range(len(others)):
                for k in range(0, k1 - k0 + 1, 10):
                    if np.isfinite(ox_firm[n, k]):
                        blk.append((float(ox[n, k]), float(oy[n, k]), sep + 45.0))
        else:
            blk = {"stand": blockers, "stand_firm": blockers_firm}.get(kind, ())
        try:
            pieces, stops, moves = _path_moves(plant, tm, seg.a, seg.b, blk)
        except NoPath:
            continue
        if not pieces:
            me.static(k0, k1 + 1, place_pose(plant, seg.b))
            return True
        plan = _sipp(stops, moves, oxx, oy, ostep, sep, k1 - k0)
        if plan is None:
            continue
        _render_plan(me, k0, k1, stops, plan, start_pose)
        return True
    # Keep the nominal move (the checker will report the conflict) rather than a jump.
    return False


def _path_moves(plant, tm, a, b, blockers):
    """Pieces, stops and moves of the transit a → b. The path that ignores other AGVs is
    computed once per pair of places and reused whenever the blockers leave it clear."""
    cache = tm.__dict__.setdefault("_route_cache", {})
    key = (a, b)
    if key not in cache:
        pieces = transit_pieces(plant, tm.rm, a, b)
        cache[key] = (pieces,) + (_moves(pieces, plant) if pieces else ([], []))
    pieces, stops, moves = cache[key]
    if blockers and pieces:
        pts = [(p.x0, p.y0) for p in pieces] + [(pieces[-1].x1, pieces[-1].y1)]
        s0, g0 = pts[0], pts[-1]
        shrunk = [(bx, by, br, math.hypot(s0[0] - bx, s0[1] - by) - 1.0, math.hypot(g0[0] - bx, g0[1] - by) - 1.0, s0, g0)
                  for bx, by, br in blockers]
        if not all(tm.rm.segment_ok(p, q, shrunk) for p, q in zip(pts, pts[1:]) if p != q):
            pieces = transit_pieces(plant, tm.rm, a, b, blockers)
            stops, moves = _moves(pieces, plant) if pieces else ([], [])
    return pieces, stops, moves


def _render_plan(me: _Track, k0, k1, stops, plan, start_pose):
    k = k0
    x, y, h = start_pose.x, start_pose.y, start_pose.theta
    for mv, td in plan:
        kd = k0 + td
        me.x[k:kd + 1], me.y[k:kd + 1], me.h[k:kd + 1], me.v[k:kd + 1], me.w[k:kd + 1] = x, y, h, 0, 0
        rel = mv.rel
        me.put(kd, rel[:, 0], rel[:, 1], rel[:, 2], rel[:, 3], rel[:, 4])
        k = kd + len(rel) - 1
        x, y, h = rel[-1, 0], rel[-1, 1], rel[-1, 2]
    me.x[k:k1 + 1], me.y[k:k1 + 1], me.h[k:k1 + 1], me.v[k:k1 + 1], me.w[k:k1 + 1] = x, y, h, 0, 0


def _assemble(timelines, tracks, plant, names, K) -> Routes:
    lim = plant.limits
    agvs = {}
    for a in names:
        tr = tracks[a]
        legs = []
        for seg in timelines[a]:
            kind = {"transit": "move", "dock": "dock", "undock": "undock"}.get(seg.kind)
            if kind is None:
                continue
            wps = [[round(float(tr.x[k]), 2), round(float(tr.y[k]), 2), round(float(wrap(tr.h[k])), 5), round(k * DT, 3),
                    round(float(tr.v[k]), 2), round(float(tr.w[k]), 4)] for k in range(seg.k0, seg.k1 + 1)]
            legs.append(Leg(len(legs), kind, seg.task, seg.station if kind != "move" else seg.b, wps))
        p0 = plant.start_pose(plant.agv(a))
        agvs[a] = AgvRoute(a, [p0.x, p0.y, p0.theta], legs)
    return Routes(agvs, DT, lim.footprint_mm + lim.safety_margin_mm, lim.footprint_mm, round((K - 1) * DT, 3), 0.0, [])


# --- action dependency graph -------------------------------------------------------------

def _chain(route: AgvRoute):
    """The AGV's whole timeline as merged positions: (xy (n,2), t_first (n,), refs)."""
    pts, times, first, last = [], [], [], []
    x0, y0 = route.start[0], route.start[1]
    pts.append((x0, y0))
    times.append(0.0)
    first.append(None)
    last.append(None)
    for leg in route.legs:
        for wi, w in enumerate(leg.waypoints):
            if abs(w[0] - pts[-1][0]) < 1e-6 and abs(w[1] - pts[-1][1]) < 1e-6:
                last[-1] = (leg.index, wi)
                if first[-1] is None:
                    first[-1] = (leg.index, wi)
                continue
            pts.append((w[0], w[1]))
            times.append(w[3])
            first.append((leg.index, wi))
            last.append((leg.index, wi))
    return np.array(pts), np.array(times), first, last


def _dependencies(routes: Routes, tracks, names, sep, K):
    """Type-2 edges of an action dependency graph on merged grid positions.

    An AGV *holds* chain point i from leaving point i-1 until reaching point i+1. Two held
    points closer than sep + both adjacent step lengths conflict; the router keeps such
    holds apart in time, so each conflicting pair has an order in the plan: the later AGV
    may not leave the point before the conflicting one until the earlier has moved on."""
    chains = {a: _chain(routes.agvs[a]) for a in names}
    dt = routes.dt
    cell = sep + 100.0
    cells = {a: _cells(chains[a][0], cell) for a in names}
    for a in names:
        pa, ta, fa, _ = chains[a]
        if len(pa) < 2:
            continue
        la = _adjacent_len(pa)
        reach_next = np.append(ta[1:], np.inf)  # when a stops holding point i
        ca = cells[a]
        for b in names:
            if a == b:
                continue
            pb, tb, _, lastb = chains[b]
            if len(pb) < 2:
                continue
            lb = _adjacent_len(pb)
            hold_start = tb - dt  # b starts holding j when it leaves j-1
            cb = cells[b]
            best_arr = np.full(len(pb), -1, dtype=np.int64)
            for c, ii_ in ca.items():
                parts = [cb[k] for k in ((c[0] + dx, c[1] + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)) if k in cb]
                if not parts:
                    continue
                jj_ = np.concatenate(parts) if len(parts) > 1 else parts[0]
                # Only pairs where a lets go of i before b takes j can be ordered edges.
                if reach_next[ii_].min() > hold_start[jj_].max() + 1e-6:
                    continue
                d = np.hypot(pa[ii_, 0][:, None] - pb[jj_, 0][None, :], pa[ii_, 1][:, None] - pb[jj_, 1][None, :])
                near = d < sep + la[ii_][:, None] + lb[jj_][None, :]
                before = reach_next[ii_][:, None] <= hold_start[jj_][None, :] + 1e-6
                I, J = np.nonzero(near & before & (jj_[None, :] >= 1))
                if I.size:
                    np.maximum.at(best_arr, jj_[J], ii_[I])
            run = -1
            legs_b = routes.agvs[b].legs
            for j in np.flatnonzero(best_arr >= 0):
                j, i = int(j), int(best_arr[j])
                if i <= run:
                    continue
                run = i
                reached, gate = fa[i + 1], lastb[j - 1]
                if reached is None or gate is None:
                    continue
                leg_b, wp_b = gate
                if wp_b == len(legs_b[leg_b].waypoints) - 1:
                    if leg_b + 1 >= len(legs_b):
                        continue
                    leg_b, wp_b = leg_b + 1, 0
                legs_b[leg_b].deps.append(Dependency(wp_b, a, reached[0], reached[1]))


def _cells(p: np.ndarray, size: float) -> dict:
    """Point indices bucketed by square cells of `size`."""
    keys = np.floor(p / size).astype(np.int64)
    order = np.lexsort((keys[:, 1], keys[:, 0]))
    k = keys[order]
    brk = np.flatnonzero(np.any(np.diff(k, axis=0) != 0, axis=1)) + 1
    out = {}
    for grp in np.split(order, brk):
        out[(int(keys[grp[0], 0]), int(keys[grp[0], 1]))] = grp
    return out


def _adjacent_len(p: np.ndarray) -> np.ndarray:
    seg = np.hypot(*(p[1:] - p[:-1]).T)
    out = np.zeros(len(p))
    out[1:] = seg
    out[:-1] = np.maximum(out[:-1], seg)
    return out
