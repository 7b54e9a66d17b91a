"""Planning from the plant's real state (a resumed run): AGVs may stand anywhere the plant
allows — docked in a lane, half-way down a lane's tape, between waypoints, at a charger.

The plan first gets every AGV that is not at its home out of the way: one that stands in a
station's lane (docked or not) backs out along it to the lane mouth, then each drives to
its home (its park pose; one with no park pose that stands in a production lane docks at a
free charger). These get-out moves are ordinary schedule tasks, routed and checked like any
other move and executed by the same executor. An AGV that carries a vessel (the run
stopped mid-layer) first goes on with that layer — the fills not done yet, the mixer, unless
it was mixed already (`Carried.fills_left`), each where it stands docked without docking
again — and takes the vessel to storage: dock, put it down (a `store` task of that layer,
which finishes it), undock; then it goes home. So no fill is poured twice and no filled
vessel waits in storage to be picked up again. The carriers take each station one after the
other. The
recipe itself is scheduled on the plant with every AGV at its home and starts when the last
get-out move has ended, so from there on the plan is the one a fresh run would make from
those homes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..model.plant import Plant, PlanningView, Pose
from .roadmap import NoPath, Roadmap
from .route import STAND_MARGIN_MM
from .schedule import Schedule, ScheduleError, Task
from .travel import DT, TravelModel, dock_s, param, transit_pieces

GET_OUT_STAGGER_S = 5.0  # get-out moves leave one after the other, this far apart
AT_HOME_MM = 40.0  # an AGV this close to its park pose (and heading) is home already
AT_HOME_RAD = math.radians(15.0)
# In a lane: on the planning view, from half-way between the lane mouth and the real
# approach pose on (the move that ends at the mouth stops short of that); on a plant
# without the view, from just beyond the approach pose.
IN_LANE_MOUTH_FRACTION = 0.5
IN_LANE_PLAIN_MM = 50.0
ASIDE_TRIES = 25  # free places nearest an AGV that must step aside, tried for a way there
CLOSES_MM = 1200.0  # an AGV this near a lane mouth with no way out around it steps aside


def lane_depth(plant: Plant, pose, from_mm: float) -> tuple[str | None, float]:
    """(station, mm beyond the approach pose) if the AGV centre stands in a station's lane:
    on its axis (within the tapes), from `from_mm` beyond the approach pose (negative:
    before it) to the end stop."""
    for st in plant.stations.values():
        ap = st.approach
        dx, dy = pose[0] - ap.x, pose[1] - ap.y
        along = dx * math.cos(ap.theta) + dy * math.sin(ap.theta)
        across = -dx * math.sin(ap.theta) + dy * math.cos(ap.theta)
        if from_mm <= along <= st.lane_mm + 50 and abs(across) < st.tape_offset_mm:
            return st.name, along
    return None, 0.0


@dataclass(frozen=True)
class Carried:
    """A vessel on an AGV when the run stopped, and the layer it is in."""
    piece: str
    layer: int
    completes_layer: bool  # mixed already: putting it down in storage finishes the layer
    # Not mixed yet: the layer's fills not done yet, (station, operation s, ml) each. Given,
    # the carrier goes on with the layer (these fills, the mixer, storage) and finishes it;
    # None puts the vessel back into storage, the layer to be done again from there.
    fills_left: tuple[tuple[str, float, float], ...] | None = None

    @property
    def continues(self) -> bool:
        """The carrier goes on with the layer's fills and mixing."""
        return not self.completes_layer and self.fills_left is not None

    @property
    def finishes_layer(self) -> bool:
        """Putting the vessel down in storage finishes its layer."""
        return self.completes_layer or self.continues


@dataclass
class StartPlan:
    home: Plant  # every AGV at its home: the plant the recipe is scheduled on
    route: Plant  # every AGV where it stands (one in a lane: docked there); what is routed
    tasks: list[Task]  # the get-out moves, from t = 0
    offset_s: float  # the recipe's schedule starts this late
    renamed: dict[str, str]  # place names of the home plant → the route plant's

    def combine(self, sched: Schedule) -> Schedule:
        """The recipe's schedule (on `home`) after the get-out moves."""
        off = self.offset_s
        tasks = list(self.tasks)
        for t in sched.tasks:
            det = {k: self.renamed.get(v, v) if k in ("from", "to") else v for k, v in t.detail.items()}
            tasks.append(replace(t, start=round(t.start + off, 3), end=round(t.end + off, 3), detail=det))
        tasks.sort(key=lambda t: (t.start, t.end, t.id))
        movers = sorted({t.agv for t in self.tasks})
        warnings = list(sched.warnings)
        if self.tasks:
            warnings.append(f"planned from the plant's state: {', '.join(movers)} first get out of the way "
                            f"({off:.0f} s); the recipe starts after that")
        battery = {a: [(round(t + off, 3), v) for t, v in pts] for a, pts in sched.battery.items()}
        return replace(sched, tasks=tasks, makespan=round(sched.makespan + off, 3),
                       lower_bound=round(sched.lower_bound + off, 3), battery=battery, warnings=warnings)


def starts_in_a_work_lane(plant: Plant) -> bool:
    """An AGV that may be moved starts docked where the recipe may work (not at a charger):
    such a plant is planned from its state."""
    return any(a.start_docked and a.movable and plant.stations[a.start_docked].type != "charging"
               for a in plant.agvs)


def start_from_state(plant: Plant, carried: dict[str, Carried] | None = None, travel=TravelModel,
                     stagger_s: float = GET_OUT_STAGGER_S, one_by_one: bool = False) -> StartPlan:
    """The get-out moves for `plant`, whose AGVs stand where they really are (start poses
    and start_docked as measured); `carried`: the vessels on AGVs, whose layers go on and
    which go into storage first. See the module docstring. `travel`: the TravelModel class
    that times the moves; `stagger_s`: how far apart the get-outs leave (the physical
    limit, planning/limit.py, times them at the fastest drive, none staggered); one_by_one:
    each get-out sets off once the one before has finished (make_plan's retry when the
    router could not time them side by side)."""
    carried = dict(carried or {})
    mouth = plant.mouth_mm if isinstance(plant, PlanningView) else 0.0
    from_mm = IN_LANE_MOUTH_FRACTION * mouth if mouth else IN_LANE_PLAIN_MM
    storage = plant.of_type("storage")[0].name if plant.of_type("storage") else None
    route_agvs, home_agvs, renamed = [], [], {}
    exits: list[_Exit] = []
    lanes = {a.name: a.start_docked or lane_depth(plant, (a.start.x, a.start.y), from_mm)[0] for a in plant.agvs}
    # Chargers that stay taken: not those a carrier leaves (it takes its vessel on first).
    chargers_taken = {a.start_docked for a in plant.agvs if a.start_docked and not (a.movable and a.name in carried)}
    evict = _chargers_to_free(plant, lanes, carried, chargers_taken)
    chargers_taken -= {lanes[n] for n in evict}
    for a in plant.agvs:
        lane = lanes[a.name]
        in_production_lane = lane is not None and plant.stations[lane].type != "charging"
        load = carried.get(a.name) if a.movable and storage is not None else None
        if not a.movable or (lane is not None and not in_production_lane and load is None and a.name not in evict):
            route_agvs.append(replace(a, start_docked=lane) if lane else a)
            home_agvs.append(route_agvs[-1])
            continue
        route = replace(a, start_docked=lane) if lane else a
        if a.park is not None:
            near = math.hypot(a.start.x - a.park.x, a.start.y - a.park.y) <= AT_HOME_MM and \
                abs(math.remainder(a.start.theta - a.park.theta, math.tau)) <= AT_HOME_RAD
            if lane is None and near and load is None:
                route_agvs.append(route)
                home_agvs.append(route)
                continue
            exits.append(_Exit(a.name, lane, f"park:{a.name}", load))
            renamed[f"start:{a.name}"] = f"park:{a.name}"
            home_agvs.append(replace(a, start=a.park, start_docked=None, park=None))
        elif in_production_lane or load is not None or _spare_on_the_floor(plant, a, lane, chargers_taken):
            free = [s.name for s in plant.of_type("charging") if s.name not in chargers_taken]
            if not free:
                where = f"stands in the lane of {lane}" if lane else f"carries {load.piece} to {storage}"
                raise ScheduleError(f"{a.name} {where} and has neither a park pose nor a free charger "
                                    f"to go to afterwards")
            chargers_taken.add(free[0])
            exits.append(_Exit(a.name, lane, free[0], load))
            home_agvs.append(replace(a, start_docked=free[0]))
        else:
            home_agvs.append(route)  # no park pose, out of every lane: it starts from here
        route_agvs.append(route)
    _step_aside(plant, route_agvs, home_agvs, exits, renamed, storage)
    route_plant = replace(plant, agvs=route_agvs)
    tasks = _get_out_tasks(plant, route_plant, exits, storage, travel(route_plant), stagger_s, one_by_one)
    end = max((t.end for t in tasks), default=0.0)
    offset = float(math.ceil(end + stagger_s)) if tasks else 0.0
    return StartPlan(replace(plant, agvs=home_agvs), route_plant, tasks, offset, renamed)


def _needs_a_charger(plant: Plant, a, lane: str | None, carried: dict) -> bool:
    """An AGV without a park pose that must go to a charger afterwards: it stands in a
    production lane, carries a vessel, or is a spare left out on the floor."""
    if not a.movable or a.park is not None:
        return False
    in_production_lane = lane is not None and plant.stations[lane].type != "charging"
    return in_production_lane or a.name in carried or (a.spare and lane is None)


def _spare_on_the_floor(plant: Plant, a, lane: str | None, chargers_taken: set) -> bool:
    """A spare (no park pose) stopped out on the floor, say on its way to take over at a
    battery exchange: it goes back to a free charger, if there is one, rather than stand
    in the way of the whole recipe."""
    return a.spare and lane is None and any(s.name not in chargers_taken for s in plant.of_type("charging"))


def _chargers_to_free(plant: Plant, lanes: dict, carried: dict, taken: set) -> set[str]:
    """AGVs with a park pose docked at chargers that go to their park poses, so that every
    AGV without one that must go to a charger (a spare left on the floor among them) has one."""
    need = sum(1 for a in plant.agvs if _needs_a_charger(plant, a, lanes[a.name], carried))
    free = sum(1 for s in plant.of_type("charging") if s.name not in taken)
    occupants = [a.name for a in plant.agvs if a.movable and a.park is not None and a.name not in carried
                 and a.start_docked and plant.stations[a.start_docked].type == "charging"]
    return set(occupants[:max(0, need - free)])


def _step_aside(plant: Plant, route_agvs: list, home_agvs: list, exits: list, renamed: dict,
                storage: str | None) -> None:
    """An AGV at its home that stands so close to the mouth of a lane a get-out uses (one
    backs out of it, docks there, or a carrier's layer goes on there) that no way out of
    that mouth passes it at the router's distance first moves aside, to the nearest free
    place that blocks no station mouth, and the recipe starts from there (its new home).
    So a spare docked at a filling station can get out although the working AGV waits at
    its start pose in front of that station."""
    lim = plant.limits
    need = lim.footprint_mm + lim.safety_margin_mm + STAND_MARGIN_MM
    mixer = plant.of_type("mixing")[0].name if plant.of_type("mixing") else None
    used = set()
    for e in exits:
        used |= {e.lane, e.dest} | _stations_of(e, storage, mixer)
    mouths = [plant.stations[s].approach for s in used if s in plant.stations]
    moving = {e.agv for e in exits}
    movable = [i for i, b in enumerate(route_agvs) if b.name not in moving and b.movable and not b.start_docked]
    standing = [i for i in movable if any(math.hypot(route_agvs[i].start.x - m.x, route_agvs[i].start.y - m.y) < need
                                          for m in mouths)]
    rm, closed = None, []
    if movable and len(standing) < len(movable):
        # Farther from the mouth, it may still close the only way out of a lane.
        rm = Roadmap(plant)
        closed = _closed_ways(plant, rm, exits, storage, mixer, [route_agvs[i].start for i in movable], need)
        for lane, _goal in closed:
            m = plant.stations[lane].approach
            standing += [i for i in movable if i not in standing
                         and math.hypot(route_agvs[i].start.x - m.x, route_agvs[i].start.y - m.y) < CLOSES_MM]
    if not standing:
        return
    rm = rm or Roadmap(plant)
    every_mouth = [st.approach for st in plant.stations.values()]
    for i in standing:
        b = route_agvs[i]
        others = [plant.start_pose(o) for o in route_agvs if o.name != b.name] + \
            [o.park for o in route_agvs if o.name in moving and o.park is not None]
        ok = rm.free.copy()
        for q in every_mouth:
            ok &= np.hypot(rm.X - q.x, rm.Y - q.y) >= need + rm.g
        for q in others:
            ok &= np.hypot(rm.X - q.x, rm.Y - q.y) >= need + rm.g
        d = np.where(ok, np.hypot(rm.X - b.start.x, rm.Y - b.start.y), np.inf)
        blockers = [(q.x, q.y, need) for q in others]
        for k in np.argsort(d, axis=None)[:ASIDE_TRIES]:
            if not np.isfinite(d.flat[k]):
                break
            p = (float(rm.X.flat[k]), float(rm.Y.flat[k]))
            aside = Pose(p[0], p[1], b.start.theta)
            try:
                rm.path((b.start.x, b.start.y), p, blockers)
            except NoPath:
                continue
            there = [aside if j == i else route_agvs[j].start for j in movable]
            if closed and _closed_ways(plant, rm, exits, storage, mixer, there, need, only=closed):
                continue  # from there it still closes a way out
            route_agvs[i] = replace(b, park=aside)
            home_agvs[[h.name for h in home_agvs].index(b.name)] = replace(b, start=aside, start_docked=None, park=None)
            renamed[f"start:{b.name}"] = f"park:{b.name}"
            exits.append(_Exit(b.name, None, f"park:{b.name}", None))
            break


def _closed_ways(plant: Plant, rm: Roadmap, exits: list, storage, mixer, standing: list, need: float,
                 only=None) -> list[tuple[str, str]]:
    """(lane, where next) of the get-outs backing out of a lane from whose mouth no way
    leads to where they go next around the AGVs `standing` (poses) still meanwhile; `only`:
    of these (lane, where next) only."""
    blockers = [(q.x, q.y, need) for q in standing]
    out = []
    for e in exits:
        if e.lane is None:
            continue
        nxt = [f for f, _op, _ml in (e.load.fills_left or ())] if e.load is not None else []
        nxt += ([mixer] if e.load is not None and e.load.continues else []) + ([storage] if e.load else [])
        goal = next((x for x in nxt if x != e.lane), e.dest)
        if only is not None and (e.lane, goal) not in only:
            continue
        try:
            transit_pieces(plant, rm, e.lane, goal, blockers)
        except NoPath:
            out.append((e.lane, goal))
    return out


@dataclass
class _Exit:
    agv: str
    lane: str | None  # the lane it stands in (docked or part-way), if any
    dest: str  # its home: a park place or a charger
    load: Carried | None  # the vessel it carries back into storage first


class _Way:
    """One get-out as it is written: where the AGV is, from when, and whether it still
    stands docked at its start (its first operation there needs no docking)."""

    def __init__(self, plant: Plant, tm: TravelModel, e: _Exit, t: float, tasks: list[Task], free_at: dict):
        self.plant, self.tm, self.e, self.t, self.tasks, self.free_at = plant, tm, e, t, tasks, free_at
        self.place = f"start:{e.agv}"
        self.docked = plant.agv(e.agv).start_docked  # the firmware said so (not only part-way)
        self.clear = param(plant, "clear_s")

    def task(self, suffix: str, kind: str, station: str | None, length: float, detail: dict, load=None) -> None:
        self.tasks.append(Task(f"{self.e.agv}.get_out{suffix}", load.piece if load else None,
                               load.layer if load else None, kind, station, self.e.agv, self.t, self.t + length,
                               {**detail, "get_out": True}))
        self.t += length

    def out_of_lane(self) -> None:
        """Back out of the lane it stands in (docked or part-way)."""
        lane = self.e.lane
        d = math.ceil(dock_s(self.plant, lane))
        self.task("_undock", "travel", None, d, {"from": lane, "to": lane, "undock": True})
        self.place, self.docked = lane, None
        self.free_at[lane] = max(self.free_at.get(lane, 0.0), self.t + self.clear)

    def visit(self, suffix: str, kind: str, station: str, op: float, detail: dict) -> None:
        """Dock at `station` (unless docked there already), do `op` seconds of `kind`, undock."""
        load = self.e.load
        undock = float(math.ceil(dock_s(self.plant, station)))
        if self.docked == station:
            self.task(suffix, kind, station, op + undock,
                      {"dock_s": 0.0, "op_s": op, "undock_s": undock, "docked_at_start": True, **detail}, load)
        else:
            if self.e.lane is not None and self.place == f"start:{self.e.agv}":
                self.out_of_lane()
            w = _window_s(self.tm, self.place, station)
            again = self.place == self.e.lane == station  # backed out, docks again (it stood part-way)
            # Leave late enough to find the lane free on arrival (waiting where it stands,
            # not in front of the lane the one before backs out of).
            self.t = self.t if again else max(self.t, self.free_at.get(station, 0.0) - w)
            self.leave_mouth(station)
            if w:
                self.task(f"_to_{station}", "travel", None, w, {"from": self.place, "to": station})
            self.t = self.t if again else max(self.t, self.free_at.get(station, 0.0))
            dock = float(math.ceil(dock_s(self.plant, station)))
            self.task(suffix, kind, station, dock + op + undock,
                      {"dock_s": dock, "op_s": op, "undock_s": undock, "docked_at_start": False, **detail}, load)
        self.place, self.docked = station, None
        self.free_at[station] = self.t + self.clear

    def leave_mouth(self, to: str) -> None:
        """Leaving the mouth of the station it backed out of (where it may have waited): that
        station is free for the next one clear_s after that."""
        at = self.place
        if at in self.plant.stations and at != to:
            self.free_at[at] = max(self.free_at.get(at, 0.0), self.t + self.clear)

    def steps(self, storage: str) -> list[tuple]:
        """The carried vessel's remaining steps, (suffix, kind, station, op s, detail) each:
        the layer's fills left and the mixer (a layer under way goes on), then storage."""
        load = self.e.load
        if load is None:
            return []
        out = [(f"_fill_{f}", "fill", f, float(math.ceil(op)), {"ml": ml})
               for f, op, ml in _fills_in_order(load, self.docked)]
        if load.continues:
            mixer = self.plant.of_type("mixing")[0].name
            out.append(("_mix", "mix", mixer, float(math.ceil(sum(self.plant.stations[mixer].times.values()))), {}))
        op = float(math.ceil(self.plant.stations[storage].times.get("dropoff", 0.0)))
        return out + [("_store", "store", storage, op, {"completes_layer": load.finishes_layer})]

    def home(self) -> None:
        if self.e.lane is not None and self.place == f"start:{self.e.agv}":
            self.out_of_lane()
        w = _window_s(self.tm, self.place, self.e.dest)
        # A charger another AGV leaves first: once that one is home (their ways would cross).
        self.t = max(self.t, self.free_at.get(self.e.dest, 0.0) - w, self.free_at.get(("home", self.e.dest), 0.0))
        self.leave_mouth(self.e.dest)
        self.task("", "travel", None, w, {"from": self.place, "to": self.e.dest})
        if self.e.dest in self.plant.stations:
            self.t = max(self.t, self.free_at.get(self.e.dest, 0.0))
            d = math.ceil(dock_s(self.plant, self.e.dest))
            self.task("_dock", "travel", None, d, {"from": self.e.dest, "to": self.e.dest, "dock": True})
        if self.e.lane is not None:
            self.free_at[("home", self.e.lane)] = self.t


def _fills_in_order(load: Carried, docked: str | None) -> list[tuple[str, float, float]]:
    """The fills left, the one at the station it stands docked at first."""
    fills = list(load.fills_left or ())
    return sorted(fills, key=lambda f: f[0] != docked)


def _stations_of(e: _Exit, storage: str | None, mixer: str | None) -> set[str]:
    if e.load is None:
        return set()
    out = {storage} | {f for f, _op, _ml in (e.load.fills_left or ())}
    return out | ({mixer} if e.load.continues else set())


def _get_out_tasks(plant: Plant, route_plant: Plant, exits: list[_Exit], storage: str | None,
                   tm: TravelModel, stagger_s: float, one_by_one: bool = False) -> list[Task]:
    """The get-out moves as schedule tasks. AGVs out on the floor leave first; those in
    lanes back out once the others have gone (one of them may stand at the very mouth a
    lane's AGV backs out to), the storage lane's first; a carrier out on the floor waits
    for all of them when someone stands in a lane it needs. A carrier goes on with its
    layer (the fills left, the mixer) where the layer is under way, drives to storage, puts
    its vessel down and leaves for its home; the carriers take each station one after the
    other, each only once the one before has backed out and had `clear_s` to get away from
    the mouth. Those in lanes first all do what they do where they stand and back out
    (so every lane's hand-over time is known), then go on. one_by_one: each sets off only
    once the one before has finished (slower, but no two of them cross)."""
    mixer = plant.of_type("mixing")[0].name if plant.of_type("mixing") else None
    occupied = {e.lane for e in exits if e.lane is not None}

    def order(e: _Exit) -> tuple:
        if e.lane is None:  # a carrier waits for the lanes it needs (or goes home to) to be cleared first
            return (3 if (_stations_of(e, storage, mixer) | {e.dest}) & occupied else 0,)
        # In the storage lane, the one part-way (nearer the mouth) backs out first.
        return (1, e.load is not None) if e.lane == storage else (2,)

    tasks: list[Task] = []
    free_at: dict[str, float] = {}
    end = lanes_from = 0.0
    later: list[tuple[_Way, list]] = []
    for n, e in enumerate(sorted(exits, key=order)):
        if e.lane is not None and lanes_from == 0.0:
            lanes_from = end
        way = _Way(plant, tm, e, max(n * stagger_s + lanes_from, end if one_by_one else 0.0), tasks, free_at)
        steps = way.steps(storage)
        if e.lane is None and order(e)[0] == 0:
            for step in steps:
                way.visit(*step)
            way.home()
            end = max(end, way.t)
            continue
        if e.lane is not None:
            if steps and way.docked == steps[0][2]:
                way.visit(*steps.pop(0))  # its first operation is where it stands docked
            else:
                way.out_of_lane()
        later.append((way, steps))
    # One that backed out waits on its lane's mouth until it goes on: nobody docks there
    # before it has left, so the next to go on is the first that needs no such lane.
    waiting = {way.e.lane: way for way, _steps in later if way.e.lane is not None}
    # So does one that waits out on the floor in front of a station's mouth.
    lim = plant.limits
    near = lim.footprint_mm + lim.safety_margin_mm + STAND_MARGIN_MM
    for way, _steps in later:
        if way.e.lane is None:
            p = plant.start_pose(plant.agv(way.e.agv))
            for st in plant.stations.values():
                if st.name not in waiting and math.hypot(p.x - st.approach.x, p.y - st.approach.y) < near:
                    waiting[st.name] = way
    # Step by step: the next to go on is the first whose next station nobody else holds
    # (stands docked in, or waits at the mouth of); after a visit, one waits at that
    # station's mouth until its next step, holding it.
    todo = [(way, list(steps) + [None]) for way, steps in later]  # None: home
    holds = waiting
    while any(q for _w, q in todo):
        def free(item):
            way, q = item
            st = way.e.dest if q[0] is None else q[0][2]
            return all(w is way for s2, w in holds.items() if s2 == st)
        live = [it for it in todo if it[1]]
        way, q = next((it for it in live if free(it)), live[0])
        if one_by_one and len(q) == len(next(s for w, s in later if w is way)) + 1:
            way.t = max(way.t, max((t.end for t in tasks), default=0.0))
        step = q.pop(0)
        way.visit(*step) if step is not None else way.home()
        for st in [st for st, w in holds.items() if w is way]:
            del holds[st]
        if q and way.place in plant.stations:
            holds.setdefault(way.place, way)
    return tasks


def _window_s(tm: TravelModel, a: str, b: str) -> float:
    return float(math.ceil(tm.window(a, b) * DT - 1e-9))  # grid steps → whole seconds

