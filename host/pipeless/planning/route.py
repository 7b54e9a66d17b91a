"""The router: collision-free timed trajectories for all AGVs, plus the action dependency
graph that lets execution follow events instead of the clock.

Method: prioritized planning with safe-interval path planning (SIPP) in continuous space
on one global time grid (travel.DT).
* The schedule fixes everything but the transits: where each AGV is docked, docking,
  undocking or parked, and when.  Those fixed parts are known for every AGV up front.
  Every AGV of the plant is routed: the schedule moves the ones it gives no work to their
  park poses (schedule._idle_moves); a spare on its charger or an AGV that may not be moved
  stands still all along, an obstacle like any other.
* Transits are planned one at a time.  Priority: by scheduled start, except that a
  transit into a station comes after the transit that leaves it (hand-over, relaxed along
  chains).  A transit not planned yet is assumed to follow its *nominal* trajectory (leave
  at once, wait half-way, arrive at the end of its window).
* A transit's geometric path comes from the roadmap (A*, shortcut, straight lane entry),
  around AGVs that stand still for STAND_S or more in the window.  Its *timing* is found by
  SIPP over stop points along that path (piece ends and points every STOP_MM): from a
  stop, the AGV may wait while the stop is safe and then drive to a later stop on the same
  straight (one ramp profile), through one turn in place, or on through one or more
  corners on arcs (curves.py; the arc samples are timed against the other AGVs like any
  others, so the separation rule below holds on the curve itself, and they stay clear of
  the static plant and of the standing AGVs the path was found around).  Turning takes
  time (turn-rate and angular-acceleration limited); the 2015 plant-wide pause is gone.
  Where a move starts or ends (a lane mouth, a park pose) the AGV turns in place.
* If no timing exists: let an overlapping lower-priority transit go first (priority swap;
  never one that arrives at the station this one leaves), then ignore the nominal guesses
  and also try paths through side points of the station mouths (VIA_MM) and beside the
  middle of its own path (SIDE_MM), then detour around every place other AGVs visit, then
  ignore standing AGVs, then reverse the priority against an already planned overlapping
  transit (_bump), and finally plan its whole group again with it first (_replan_group).
  What still fails is reported in Routes.failures (and plan.make_plan re-schedules with
  more room); its nominal move stays in the routes, so such a plan is never one to execute.
* Separation on the grid: |p - q| ≥ footprint + margin + 2·(both AGVs' per-step motion),
  so that points the AGVs hold at the same time are never closer than footprint + margin.
  That is what makes the dependency graph (depgraph.py) delay-robust.
* Timing: each group (transits whose windows overlap, chained) is timed on its own — its
  nominal moves and its transits, wall and thread-CPU time; the whole-plan work (set-up,
  legs, dependency graph) is Routes.overhead_ms. Routes.router_ms_max_group counts all of
  it against the slowest group.
* Reuse: paths (and their stop points and moves) per pair of places, via and blockers live
  in the TravelModel, across groups and routing attempts; one transit's searches share the
  free intervals of each stop point and the AGVs near each move (_Window) over every mode
  and via they try; a move is sampled only once a search tries it.
"""

from __future__ import annotations

import gc
import heapq
import math
import time
from dataclasses import asdict, dataclass, field
from functools import cached_property

import numpy as np

from .depgraph import add_dependencies
from .curves import corner_moves
from .motion import Piece, line, wrap
from ..model.create import WHEELBASE_MM
from ..model.plant import Plant, Pose
from .roadmap import NoPath, pack_blockers, place_pose
from .schedule import Schedule
from .travel import DT, TravelModel, ticks, transit_pieces

STOP_MM = 250.0
MAX_EXPANSIONS = 400  # SIPP states per search before giving up
STAND_S = 3.0  # an AGV standing this long in a transit window is routed around
STAND_MARGIN_MM = 45.0  # paths keep this much more than the separation from a standing AGV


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
    depgraph_ms: float = 0.0  # assembling the legs and building the dependency graph
    overhead_ms: float = 0.0  # whole-plan work outside the groups: set-up + depgraph_ms
    overhead_cpu_ms: float = 0.0  # the same as thread CPU time
    attempts: list[dict] = field(default_factory=list)  # plan.make_plan: every routing attempt

    @property
    def router_ms_max_group(self) -> float:
        """The slowest group's routing time (its nominal moves and its transits) plus all the
        whole-plan work (set-up, leg assembly, dependency graph): done once for all groups,
        so counting all of it against each group is an upper bound."""
        return max((g["ms"] for g in self.groups), default=0.0) + self.overhead_ms

    @property
    def router_cpu_ms_max_group(self) -> float:
        """router_ms_max_group in thread CPU time (not inflated by other load on the machine)."""
        return max((g.get("cpu_ms", 0.0) for g in self.groups), default=0.0) + self.overhead_cpu_ms

    def to_dict(self) -> dict:
        """The plan's routes. Of the measured durations only router_ms and each group's ms
        are written (a plan file holds decisions; same inputs, same file but for those)."""
        d = asdict(self)
        for k in ("depgraph_ms", "overhead_ms", "overhead_cpu_ms", "attempts"):
            d.pop(k)
        d["groups"] = [{k: v for k, v in g.items() if k != "cpu_ms"} for g in d["groups"]]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Routes":
        agvs = {}
        for name, r in d["agvs"].items():
            legs = [Leg(l["index"], l["kind"], l["task"], l["station"], l["waypoints"],
                        [Dependency(**x) for x in l["deps"]]) for l in r["legs"]]
            agvs[name] = AgvRoute(r["name"], r["start"], legs)
        return cls(agvs, d["dt"], d["separation_mm"], d["footprint_mm"], d["horizon"], d["router_ms"], d["groups"],
                   d.get("failures", []), d.get("depgraph_ms", 0.0), d.get("overhead_ms", 0.0),
                   d.get("overhead_cpu_ms", 0.0), d.get("attempts", []))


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
    """The drive from stop i to stop j. Sampled only when a search first looks at it: a
    path has many more moves than any timing of it tries."""
    i: int
    j: int
    piece: Piece | None = None  # a straight or a turn: sampled when first needed
    given: np.ndarray | None = None  # else its samples: through a corner on an arc (curves.py)
    curved: bool = False

    @cached_property
    def n(self) -> int:
        """Grid steps of the move (Piece.sample's count, without sampling)."""
        if self.piece is None:
            return len(self.given) - 1
        return max(1, int(math.ceil(self.piece.duration / DT - 1e-9)))

    @cached_property
    def rel(self) -> np.ndarray:
        """(n+1, 5): x, y, heading, v, w at r*DT."""
        return self.given if self.piece is None else self.piece.sample(DT)

    @cached_property
    def step(self) -> np.ndarray:
        return _steps(self.rel[:, 0], self.rel[:, 1])


def _moves(pieces: list[Piece], plant: Plant, rm=None, curve_last: bool = True, blockers=()):
    """Stop points and the moves between them: straight hops and turns in place, and (with
    the roadmap `rm`) curved moves through the corners (curves.py), each sample clear of
    the static plant and of the standing AGVs `blockers` the path was found around (an
    arc cuts its corner: it must stay in the free space the polyline was found in, or it
    takes a corridor the router's later transits count on). `curve_last`: the corner
    before the last straight may be driven on an arc (not where that straight is a dock
    lane's entry: its mouth is turned onto in place)."""
    lim = plant.limits
    stops = [(pieces[0].x0, pieces[0].y0, pieces[0].th)]
    moves: list[_Move] = []
    lines: list[tuple[int, list[int]]] = []  # (piece index, its stops from its start)
    for pi, p in enumerate(pieces):
        base = len(stops) - 1
        if p.kind == "turn":
            stops.append((p.x0, p.y0, p.th1))
            moves.append(_Move(base, base + 1, p))
            continue
        L = p.ramp.dist
        k = max(1, int(math.ceil(L / STOP_MM)))
        lines.append((pi, list(range(base, base + k + 1))))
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
                moves.append(_Move(base + q0, base + q1, sub))
    if rm is not None:
        if not curve_last and lines and lines[-1][0] == len(pieces) - 1:
            lines = lines[:-1]
        chains = _chains(pieces, lines, stops)
        shrunk = pack_blockers(_shrunk(pieces, blockers))
        clear = lambda x, y: rm.points_ok(x, y, shrunk)  # noqa: E731
        for i, j, rel in corner_moves(chains, lim, DT, max(WHEELBASE_MM.values()), clear):
            moves.append(_Move(i, j, given=rel, curved=True))
    return stops, moves


def _shrunk(pieces, blockers):
    """The blockers (x, y, radius) as Roadmap.path shrinks them: the AGV may start and end
    that close to one."""
    s0, g0 = (pieces[0].x0, pieces[0].y0), (pieces[-1].x1, pieces[-1].y1)
    return [(bx, by, br, math.hypot(s0[0] - bx, s0[1] - by) - 1.0, math.hypot(g0[0] - bx, g0[1] - by) - 1.0, s0, g0)
            for bx, by, br in blockers]


def _chains(pieces, lines, stops):
    """Runs of consecutive straights joined by a corner that is not a reversal, each line
    as its stops [(index, (x, y))] (curves.corner_moves)."""
    chains: list[list] = []
    prev = None
    for pi, idx in lines:
        pts = [(i, (stops[i][0], stops[i][1])) for i in idx]
        joined = prev is not None and (pi == prev + 1 or (
            pi == prev + 2 and abs(wrap(pieces[prev + 1].th1 - pieces[prev + 1].th)) < math.pi - 0.05))
        if joined:
            chains[-1].append(pts)
        else:
            chains.append([pts])
        prev = pi
    return [c for c in chains if len(c) > 1]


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


class _Window:
    """The other AGVs over one transit's window as one search sees them, with what every
    search of that transit can share: the free intervals of each stop point and, per move,
    the AGVs near it (the same paths and moves come back in each mode and via tried)."""

    def __init__(self, ox, oy, ostep, sep):
        self.T = ox.shape[1]
        self.finite = ~np.isnan(ox)
        self.oxf, self.oyf = np.nan_to_num(ox, nan=1e9), np.nan_to_num(oy, nan=1e9)
        self.ostep, self.sep = ostep, sep
        self._stops: dict[tuple[float, float], tuple] = {}
        self._near: dict[int, tuple[_Move, np.ndarray, np.ndarray]] = {}  # by id, the move kept alive

    def stop(self, x, y):
        """(free at step 0, free intervals as [(lo, hi)], the same as two arrays) of a stop point."""
        key = (x, y)
        if key not in self._stops:
            if self.oxf.shape[0] == 0:
                ok = np.ones(self.T, bool)
            else:
                d = np.hypot(self.oxf - x, self.oyf - y)
                ok = ~np.any(self.finite & (d < self.sep + 2.0 * self.ostep + 1.0), axis=0)
            iv = _intervals(ok)
            self._stops[key] = (bool(ok[0]), iv, (np.array([lo for lo, _ in iv], dtype=np.int64),
                                                  np.array([hi for _, hi in iv], dtype=np.int64)))
        return self._stops[key]

    def near_agents(self, mv):
        """The other AGVs that come within reach of this move at some step of the window,
        and for them together the running count of the steps at which one of them does
        (what _free_departures uses to skip departures with no one near). Within reach:
        closer to the box of the move's end points than the separation widened by both
        AGVs' largest step and a millimetre for rounding, so never a miss of the exact test;
        the move itself is not sampled for this (most moves are never tried)."""
        key = id(mv)
        if key not in self._near:
            pc = mv.piece
            if pc is None:  # an arc: its own samples bound it
                q_step = float(mv.step.max()) + 1.0
                x0, x1 = mv.rel[:, 0].min() - 1.0, mv.rel[:, 0].max() + 1.0
                y0, y1 = mv.rel[:, 1].min() - 1.0, mv.rel[:, 1].max() + 1.0
            else:
                q_step = (pc.ramp.peak * DT if pc.kind == "line" else 0.0) + 1.0
                x0, x1 = min(pc.x0, pc.x1) - 1.0, max(pc.x0, pc.x1) + 1.0
                y0, y1 = min(pc.y0, pc.y1) - 1.0, max(pc.y0, pc.y1) + 1.0
            dx = np.maximum(0.0, np.maximum(x0 - self.oxf, self.oxf - x1))
            dy = np.maximum(0.0, np.maximum(y0 - self.oyf, self.oyf - y1))
            r = self.sep + 2.0 * (self.ostep + q_step) + 2.0
            reach = dx * dx + dy * dy < r * r
            rel_ag = np.flatnonzero(np.any(reach, axis=1))
            self._near[key] = (mv, rel_ag, np.concatenate(([0], np.cumsum(np.any(reach[rel_ag], axis=0)))))
        return self._near[key][1:]


def _sipp(stops, moves, win: _Window, deadline):
    """Earliest timing that reaches the last stop by `deadline` (relative steps) and can
    wait there until the deadline. win: the other AGVs on the window (deadline+1 steps)."""
    per_stop = [win.stop(x, y) for (x, y, _) in stops]
    ivs = [iv for _, iv, _ in per_stop]
    ivarr = [arr for _, _, arr in per_stop]
    out_moves: dict[int, list[_Move]] = {}
    for mv in moves:
        out_moves.setdefault(mv.i, []).append(mv)
    if not per_stop[0][0]:
        return None
    goal = len(stops) - 1
    oxf, oyf, ostep, finite, sep = win.oxf, win.oyf, win.ostep, win.finite, win.sep

    def iv_of(s, k):
        for n_, (lo, hi) in enumerate(ivs[s]):
            if lo <= k <= hi:
                return n_
        return None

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
            return _unwind(parent, state)
        for mv in out_moves.get(s, ()):
            n = mv.n
            last_td = min(hi, deadline - n)
            if last_td < arr:
                continue
            good = _free_departures(mv, np.arange(arr, last_td + 1), *win.near_agents(mv), oxf, oyf, ostep, finite, sep)
            for jv, ta in _arrival_intervals(good + n, ivarr[mv.j]):
                st2 = (mv.j, jv)
                if ta < best.get(st2, 1 << 30):
                    best[st2] = ta
                    parent[st2] = (state, mv, ta - n)
                    heapq.heappush(heap, (ta, st2))
    return None


def _unwind(parent: dict, state) -> list:
    """The (move, departure) steps from the start to `state`."""
    path = []
    while parent[state] is not None:
        prev, mv, td = parent[state]
        path.append((mv, td))
        state = prev
    return path[::-1]


def _free_departures(mv, tds, rel_ag, busy, oxf, oyf, ostep, finite, sep):
    """The departure steps of `tds` at which the whole move keeps its separation from the
    nearby AGVs `rel_ag` (each position's step length widening the margin). busy: the
    running count of steps at which one of them is within reach of the move at all; only
    departures whose move overlaps such a step are tested point by point."""
    if not rel_ag.size:
        return tds
    n = mv.n
    test = busy[tds + n + 1] - busy[tds] > 0
    if not test.any():
        return tds
    sub = tds[test]
    qx, qy, qstep = mv.rel[:, 0], mv.rel[:, 1], mv.step
    K = sub[:, None] + np.arange(n + 1)[None, :]  # (D, n+1)
    px, py, ps, pf = oxf[rel_ag][:, K], oyf[rel_ag][:, K], ostep[rel_ag][:, K], finite[rel_ag][:, K]
    d = np.hypot(px - qx[None, None, :], py - qy[None, None, :])
    bad = np.zeros(len(tds), bool)
    bad[test] = np.any(pf & (d < sep + 2.0 * (ps + qstep[None, None, :]) + 1.0), axis=(0, 2))
    return tds[~bad]


def _arrival_intervals(ta_all, intervals) -> list[tuple[int, int]]:
    """For arrival steps (ascending), the free intervals of the next stop they land in:
    [(interval index, earliest arrival in it)]."""
    lo_j, hi_j = intervals
    if ta_all.size == 0 or lo_j.size == 0:
        return []
    idx = np.searchsorted(lo_j, ta_all, side="right") - 1
    valid = (idx >= 0) & (ta_all <= hi_j[np.maximum(idx, 0)])
    iv, ta = idx[valid], ta_all[valid]
    if iv.size == 0:
        return []
    # Arrivals ascend, so their intervals do: the first arrival in each is where it changes.
    first = np.flatnonzero(np.concatenate(([True], iv[1:] != iv[:-1])))
    return list(zip(iv[first].tolist(), ta[first].tolist()))


# --- the router --------------------------------------------------------------------------

def route(sched: Schedule, plant: Plant, tm: TravelModel | None = None) -> Routes:
    """Collision-free trajectories and dependency graph for every AGV of the schedule."""
    # The router allocates ~10⁵ small acyclic objects (waypoint lists, search states):
    # Python's cyclic collector scanning them while they are made costs up to half the
    # routing time and finds nothing to free, so it waits until the routes are done.
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        return _route(sched, plant, tm)
    finally:
        if was_enabled:
            gc.enable()


def _route(sched: Schedule, plant: Plant, tm: TravelModel | None) -> Routes:
    tm = tm or TravelModel(plant)
    t_setup, c_setup = time.perf_counter(), time.thread_time()
    lim = plant.limits
    sep = lim.footprint_mm + lim.safety_margin_mm
    # AGVs outside the schedule's selection: their moves out of the way (if any) are in
    # the schedule; otherwise they stand at their start poses all along, obstacles.
    names = list(sched.agvs) + [a.name for a in plant.agvs if a.name not in sched.agvs]
    timelines = {a: _timeline(sched, plant, a) for a in names}
    K = max([s.k1 for tl in timelines.values() for s in tl] + [0]) + ticks(5.0) + 1
    tracks, tentative, transits = _fixed_parts(timelines, plant, names, K)
    transits.sort(key=_handover_priority(transits, plant))
    groups = _groups(transits)
    gidx = {id(seg): g for g, members in enumerate(groups) for (_, _, seg) in members}
    group_ms = [0.0] * len(groups)
    group_cpu = [0.0] * len(groups)  # thread CPU time: what the machine's load does not inflate
    overhead_ms = (time.perf_counter() - t_setup) * 1000
    overhead_cpu = (time.thread_time() - c_setup) * 1000
    _render_nominals(transits, tracks, names, plant, tm, sep, gidx, group_ms, group_cpu)
    failures = _plan_transits(transits, tracks, tentative, plant, tm, sep, gidx, group_ms, group_cpu)
    t0, c0 = time.perf_counter(), time.thread_time()
    routes, arrays = _assemble(timelines, tracks, plant, names, K)
    routes.failures = failures
    add_dependencies(routes, names, sep, Dependency, arrays)
    routes.depgraph_ms = round((time.perf_counter() - t0) * 1000, 2)
    routes.overhead_ms = round(overhead_ms + routes.depgraph_ms, 2)
    routes.overhead_cpu_ms = round(overhead_cpu + (time.thread_time() - c0) * 1000, 2)
    routes.groups = [{"t0": round(m[0][2].k0 * DT, 2), "t1": round(max(s.k1 for _, _, s in m) * DT, 2),
                      "moves": [f"{a}:{s.task}" for _, a, s in m], "ms": round(ms, 2), "cpu_ms": round(cpu, 2)}
                     for m, ms, cpu in zip(groups, group_ms, group_cpu)]
    routes.router_ms = round(sum(group_ms) + routes.overhead_ms, 2)
    return routes


def _fixed_parts(timelines, plant: Plant, names: list[str], K: int):
    """Every AGV's track with its fixed parts: static stays, docking, undocking. A transit
    not planned yet is assumed to follow its nominal trajectory (leave at once, no waiting;
    `tentative`). Returns (tracks, tentative, [(k0, agv, transit segment)])."""
    tracks = {a: _Track(K) for a in names}
    pose_now = {a: plant.start_pose(plant.agv(a)) for a in names}
    transits = []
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
    return tracks, tentative, transits


def _handover_priority(transits, plant: Plant):
    """The planning order's sort key: by start, except that a transit into a station waits
    for the transit out of it that hands the station over (the leaving AGV must get out of
    the way first)."""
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
    return prio


def _render_nominals(transits, tracks, names, plant: Plant, tm: TravelModel, sep: float, gidx,
                     group_ms: list[float], group_cpu: list[float]) -> None:
    """Nominal trajectories go around the AGVs standing where the transit begins. A nominal
    only matters to transits of its own group (groups do not overlap in time), so its
    cost counts towards that group."""
    origin = {id(seg): {b: (float(tracks[b].x[seg.k0]), float(tracks[b].y[seg.k0])) for b in names} for k0, a, seg in transits}
    for k0, a, seg in transits:
        t0, c0 = time.perf_counter(), time.thread_time()
        me = tracks[a]
        s0 = (me.x[seg.k0], me.y[seg.k0])
        blk = [(bx, by, sep + STAND_MARGIN_MM) for b, (bx, by) in origin[id(seg)].items() if b != a]
        _render_nominal(me, seg, plant, tm, Pose(float(s0[0]), float(s0[1]), float(me.h[seg.k0])), blk)
        group_ms[gidx[id(seg)]] += (time.perf_counter() - t0) * 1000
        group_cpu[gidx[id(seg)]] += (time.thread_time() - c0) * 1000


def _plan_transits(transits, tracks, tentative, plant: Plant, tm: TravelModel, sep: float, gidx,
                   group_ms: list[float], group_cpu: list[float]) -> list[str]:
    """Plan every transit in priority order (a priority swap, then firm/detour/free modes,
    then a bump of an already planned one when it does not fit); the failures' messages."""
    failures = []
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
        t0, c0 = time.perf_counter(), time.thread_time()
        ok = plan(a, seg, ("all",))
        if not ok:
            # Priority swap: let an overlapping later transit go first, then retry — but
            # never one that arrives where this one leaves from: planned first, it would
            # take the station mouth before this AGV has got out of the way.
            for _, b, other in transits[n + 1:]:
                if other.k0 > seg.k1:
                    break
                if other.b == seg.a and seg.a in plant.stations:
                    continue
                if b != a and id(other) not in done and plan(b, other, ("all",)):
                    if plan(a, seg, ("all",)):
                        ok = True
                        break
        if not ok:
            ok = plan(a, seg, ("firm", "detour", "free"))
        if not ok:
            ok = _bump(a, seg, transits, done, tracks, tentative, plant, tm, sep)
        if not ok:
            ok = _replan_group(a, seg, transits, done, tracks, tentative, plant, tm, sep, gidx)
        group_ms[gidx[id(seg)]] += (time.perf_counter() - t0) * 1000
        group_cpu[gidx[id(seg)]] += (time.thread_time() - c0) * 1000
        if not ok:
            failures.append(f"{a} {seg.task}: no collision-free timing from {seg.a} to {seg.b} "
                            f"within its window {seg.k0 * DT:.1f}–{seg.k1 * DT:.1f} s")
    return failures


def _bump(a, seg, transits, done, tracks, tentative, plant, tm, sep) -> bool:
    """Reverse a priority: an already planned transit of another AGV that overlaps this one
    in time (say, one that passes the station mouth this AGV stands on when its window
    opens, planned as if it would leave at once) is planned again *after* this one. Not the
    transit that hands over the station this one arrives at (that one must go first). On
    failure everything is restored."""
    def save(b, sg):
        return _save_window(tracks[b], sg)

    def restore(b, sg, saved):
        _restore_window(tracks[b], tentative[b], sg, saved)

    mine = save(a, seg)
    for _, b, other in transits:
        if other.k0 > seg.k1:
            break
        if b == a or id(other) not in done or other.k1 < seg.k0 or (other.a == seg.b and seg.b in plant.stations):
            continue
        theirs = save(b, other)
        tentative[b][other.k0 + 1:other.k1] = True  # its plan becomes a guess again
        if _plan_transit(a, seg, tracks, tentative, plant, tm, sep, ("firm",)):
            tentative[b][other.k0:other.k1 + 1] = False
            if _plan_transit(b, other, tracks, tentative, plant, tm, sep, ("firm", "detour")):
                return True
        restore(b, other, theirs)
        restore(a, seg, mine)
    return False


def _replan_group(a, seg, transits, done, tracks, tentative, plant, tm, sep, gidx) -> bool:
    """Re-plan the transit's whole group with it ahead of every already planned one (but
    behind those that hand over the station it arrives at; failing that, ahead of them
    too). Where one reversed priority (_bump) is not enough — an AGV that must leave a
    station mouth down the corridor two others are coming up, each planned before it, one
    of them waiting where its path runs — the transit that did not fit takes its path
    first and the others plan around it. The whole group, because a transit planned after
    one that moves now may have counted on where that one was (groups do not overlap in
    time, so nothing outside the group can have). On failure everything is restored."""
    members = [(b, other) for _, b, other in transits
               if other is not seg and id(other) in done and gidx[id(other)] == gidx[id(seg)]]
    if not members:
        return False
    saved = [(b, sg, _save_window(tracks[b], sg)) for b, sg in [(a, seg)] + members]
    for b, sg, _arrs in saved:
        tentative[b][sg.k0 + 1:sg.k1] = True  # every plan of the group becomes a guess again

    def restore() -> bool:
        for b, sg, arrs in saved:
            _restore_window(tracks[b], tentative[b], sg, arrs)
        return False

    # The transits that hand over the station this one arrives at still go first (they must
    # get out of its way); failing that, this one before all of them.
    handing = [(b, o) for b, o in members if o.a == seg.b and seg.b in plant.stations]
    orders = [handing + [(a, seg)] + [m for m in members if m not in handing]]
    if handing:
        orders.append([(a, seg)] + members)
    for order in orders:
        for b, sg in order:
            ok = (_plan_transit(b, sg, tracks, tentative, plant, tm, sep, ("all",))
                  or _plan_transit(b, sg, tracks, tentative, plant, tm, sep, ("firm", "detour", "free")))
            if not ok:
                break
            tentative[b][sg.k0:sg.k1 + 1] = False
        else:
            return True
        restore()
        for b, sg, _arrs in saved:
            tentative[b][sg.k0 + 1:sg.k1] = True
    return restore()


def _save_window(tr: _Track, sg) -> tuple:
    """A copy of the track over a transit's window (to put back when a re-plan fails)."""
    sl = slice(sg.k0, sg.k1 + 1)
    return tr.x[sl].copy(), tr.y[sl].copy(), tr.h[sl].copy(), tr.v[sl].copy(), tr.w[sl].copy()


def _restore_window(tr: _Track, tentative: np.ndarray, sg, saved: tuple) -> None:
    """The saved track back over the window, planned (not a guess) again."""
    sl = slice(sg.k0, sg.k1 + 1)
    tr.x[sl], tr.y[sl], tr.h[sl], tr.v[sl], tr.w[sl] = saved
    tentative[sg.k0:sg.k1 + 1] = False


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
            pieces = _pieces(plant, tm, seg.a, seg.b, blk)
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
    n = len(xs)
    # A hold starts where a known position differs from the one before; it lasts until
    # the next step that does not hold it.
    breaks = np.flatnonzero(~same)
    starts = np.flatnonzero(ok & ~same)
    nxt = np.searchsorted(breaks, starts, side="right")
    ends = np.where(nxt < len(breaks), breaks[np.minimum(nxt, len(breaks) - 1)] - 1, n - 1)
    keep = starts[ends - starts >= min(min_len, n - 1)]
    return [(float(xs[k]), float(ys[k])) for k in keep]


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
                out.append((bx, by, sep + STAND_MARGIN_MM))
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
    windows = {"all": _Window(ox, oy, ostep, sep)}
    if any(m != "all" for m in modes):
        windows["firm"] = _Window(ox_firm, oy, ostep, sep)
    table = {"all": ("stand", "all"), "firm": ("stand_firm", "firm"), "free": ("none", "firm"), "detour": ("every", "firm")}
    for kind, win in (table[m] for m in modes):
        if kind == "every":
            # Around every place another AGV is at (sampled each second) in the window.
            blk = list(blockers_firm)
            for n in range(len(others)):
                for k in range(0, k1 - k0 + 1, 10):
                    if np.isfinite(ox_firm[n, k]):
                        blk.append((float(ox[n, k]), float(oy[n, k]), sep + STAND_MARGIN_MM))
        else:
            blk = {"stand": blockers, "stand_firm": blockers_firm}.get(kind, ())
        # With only firm obstacles, also try the paths through the side points of a busy
        # station mouth (_vias): the shortest path into a mouth often runs down the very
        # corridor the AGV handing the station over leaves by.
        for via in (None,) + (_vias(plant, tm, seg) if kind == "stand_firm" else ()):
            try:
                pieces, stops, moves = _path_moves(plant, tm, seg.a, seg.b, blk, via)
            except NoPath:
                continue
            if not pieces:
                me.static(k0, k1 + 1, place_pose(plant, seg.b))
                return True
            plan = _sipp(stops, moves, windows[win], k1 - k0)
            if plan is None:
                continue
            _render_plan(me, k0, k1, stops, plan, start_pose)
            return True
    # No timing: the caller reports it in Routes.failures (make_plan re-schedules).
    return False


VIA_MM = 600.0  # side points this far from a station mouth: outside sep of an AGV on it
VIA_DEG = (60.0, -60.0, 110.0, -110.0, 0.0)


def _vias(plant, tm, seg) -> tuple:
    """Points around the mouth of the station a transit arrives at or leaves from, at
    VIA_MM from it, at VIA_DEG from its outward lane axis; only free ones, and only where
    the straight between the point and the mouth is free. Then points beside the middle
    of the transit's own path (_side_vias)."""
    out = []
    for place in (seg.b, seg.a):
        if place not in plant.stations:
            continue
        m = plant.stations[place].approach
        for deg in VIA_DEG:
            ang = m.theta + math.pi + math.radians(deg)
            p = (m.x + VIA_MM * math.cos(ang), m.y + VIA_MM * math.sin(ang))
            if tm.rm.point_ok(p[0], p[1], ()) and tm.rm.segment_ok(p, (m.x, m.y), ()):
                out.append(p)
    return tuple(out) + _side_vias(plant, tm, seg)


SIDE_MM = (700.0, 1100.0)  # beside a path's middle: one lane over (more than the separation) and two


def _side_vias(plant, tm, seg) -> tuple:
    """Free points SIDE_MM to either side of the middle of the transit's shortest path. Two
    AGVs whose shortest paths run along one line in opposite directions (a swap between
    two stations, a return home against the traffic) cannot pass on those paths whatever
    their timing; through one of these points one drives a lane beside the other's."""
    key = ("side vias", seg.a, seg.b)
    if key not in tm.paths:
        out = []
        try:
            pieces = _pieces(plant, tm, seg.a, seg.b)
        except NoPath:
            pieces = []
        lines = [p for p in pieces if p.kind == "line" and p.ramp.dist > 1.0]
        total = sum(p.ramp.dist for p in lines)
        acc = 0.0
        for p in lines:
            if total > 4 * STOP_MM and acc + p.ramp.dist >= total / 2:
                f = (total / 2 - acc) / p.ramp.dist
                mx, my = p.x0 + (p.x1 - p.x0) * f, p.y0 + (p.y1 - p.y0) * f
                nx, ny = -(p.y1 - p.y0) / p.ramp.dist, (p.x1 - p.x0) / p.ramp.dist
                for d in SIDE_MM:
                    for side in (1.0, -1.0):
                        q = (mx + side * d * nx, my + side * d * ny)
                        if tm.rm.point_ok(q[0], q[1], ()):
                            out.append(q)
                break
            acc += p.ramp.dist
        tm.paths[key] = tuple(out)
    return tm.paths[key]


def _path_moves(plant, tm, a, b, blockers, via=None):
    """Pieces, stops and moves of the transit a → b (through `via`). The path that ignores
    other AGVs is computed once per pair of places and reused whenever the blockers leave
    it clear. The plant's planning entry `curves` (default true; make_plan sets it) says
    whether corners may be driven on arcs."""
    curves = bool(plant.planning.get("curves", True))

    def with_moves(blk):
        key = ("moves", a, b, via, _blockers_key(blk), curves)
        if key not in tm.paths:
            pieces = _pieces(plant, tm, a, b, blk, via)
            rm = tm.rm if curves else None
            tm.paths[key] = (pieces,) + (_moves(pieces, plant, rm, b not in plant.stations, blk) if pieces else ([], []))
        return tm.paths[key]

    pieces, stops, moves = with_moves(())
    if blockers and pieces:
        key = ("clear", a, b, via, _blockers_key(blockers))
        if key not in tm.paths:
            pts = [(p.x0, p.y0) for p in pieces] + [(pieces[-1].x1, pieces[-1].y1)]
            shrunk = pack_blockers(_shrunk(pieces, blockers))
            tm.paths[key] = all(tm.rm.segment_ok(p, q, shrunk) for p, q in zip(pts, pts[1:]) if p != q)
        if not tm.paths[key]:
            pieces, stops, moves = with_moves(blockers)
        else:
            # the path is clear of them; its arcs, which cut the corners, must be too
            ckey = ("curves clear", a, b, via, _blockers_key(blockers), curves)
            if ckey not in tm.paths:
                shrunk = pack_blockers(_shrunk(pieces, blockers))
                tm.paths[ckey] = [mv for mv in moves if not mv.curved
                                  or tm.rm.points_ok(mv.rel[:, 0], mv.rel[:, 1], shrunk)]
            moves = tm.paths[ckey]
    return pieces, stops, moves


def _blockers_key(blockers) -> tuple:
    return tuple(sorted((round(bx), round(by), round(br)) for bx, by, br in blockers))


def _pieces(plant, tm, a, b, blockers=(), via=None):
    """transit_pieces, remembered in tm.paths for every (places, via, blockers): the same
    transits recur in every group (and every routing attempt) with the AGVs standing at the
    same parks and stations. A NoPath is remembered too."""
    key = ("pieces", a, b, via, _blockers_key(blockers))
    if key not in tm.paths:
        try:
            tm.paths[key] = transit_pieces(plant, tm.rm, a, b, blockers, via)
        except NoPath as exc:
            tm.paths[key] = exc
    out = tm.paths[key]
    if isinstance(out, NoPath):
        raise out
    return out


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


def _assemble(timelines, tracks, plant, names, K) -> tuple[Routes, dict[str, list[np.ndarray]]]:
    """The routes, and each leg's waypoints also as an array (for the dependency graph)."""
    lim = plant.limits
    agvs, arrays = {}, {}
    for a in names:
        tr = tracks[a]
        # Rounded once for the whole track; each leg is a slice of it.
        ks = np.arange(K)
        full = np.column_stack([np.round(tr.x, 2), np.round(tr.y, 2), np.round(np.arctan2(np.sin(tr.h), np.cos(tr.h)), 5),
                                np.round(ks * DT, 3), np.round(tr.v, 2), np.round(tr.w, 4)])
        legs, arrs = [], []
        for seg in timelines[a]:
            kind = {"transit": "move", "dock": "dock", "undock": "undock"}.get(seg.kind)
            if kind is None:
                continue
            w = full[seg.k0:seg.k1 + 1]
            legs.append(Leg(len(legs), kind, seg.task, seg.station if kind != "move" else seg.b, w.tolist()))
            arrs.append(w)
        p0 = plant.start_pose(plant.agv(a))
        # Rounded as the waypoints are: an AGV that stands anywhere (a resume) does not
        # "jump" the rounding onto its first waypoint.
        agvs[a] = AgvRoute(a, [round(p0.x, 2), round(p0.y, 2), round(p0.theta, 5)], legs)
        arrays[a] = arrs
    routes = Routes(agvs, DT, lim.footprint_mm + lim.safety_margin_mm, lim.footprint_mm, round((K - 1) * DT, 3), 0.0, [])
    return routes, arrays
