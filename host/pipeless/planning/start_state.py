"""Planning from the plant's real state (a resumed run): AGVs may stand anywhere the plant
allows — docked in a lane, half-way down a lane's tape, between waypoints, at a charger.

The plan first gets every AGV that is not at its home out of the way: one that stands in a
station's lane (docked or not) backs out along it to the lane mouth, then each drives to
its home (its park pose; one with no park pose that stands in a production lane docks at a
free charger). These get-out moves are ordinary schedule tasks, routed and checked like any
other move and executed by the same executor. An AGV that carries a vessel (the run
stopped mid-layer) first takes it back to storage — out of its lane, to storage, dock, put
it down (a `store` task of that layer; it finishes the layer if the vessel was mixed),
undock — and then goes home; the carriers take the storage lane one after the other. The
recipe itself is scheduled on the plant with every AGV at its home and starts when the last
get-out move has ended, so from there on the plan is the one a fresh run would make from
those homes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..model.plant import Plant, PlanningView
from .schedule import Schedule, ScheduleError, Task
from .travel import DT, TravelModel, dock_s, param

GET_OUT_STAGGER_S = 5.0  # get-out moves leave one after the other, this far apart
AT_HOME_MM = 40.0  # an AGV this close to its park pose (and heading) is home already
AT_HOME_RAD = math.radians(15.0)
# In a lane: on the planning view, from half-way between the lane mouth and the real
# approach pose on (the move that ends at the mouth stops short of that); on a plant
# without the view, from just beyond the approach pose.
IN_LANE_MOUTH_FRACTION = 0.5
IN_LANE_PLAIN_MM = 50.0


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


def start_from_state(plant: Plant, carried: dict[str, Carried] | None = None) -> StartPlan:
    """The get-out moves for `plant`, whose AGVs stand where they really are (start poses
    and start_docked as measured); `carried`: the vessels on AGVs, which go back into
    storage first. See the module docstring."""
    carried = dict(carried or {})
    mouth = plant.mouth_mm if isinstance(plant, PlanningView) else 0.0
    from_mm = IN_LANE_MOUTH_FRACTION * mouth if mouth else IN_LANE_PLAIN_MM
    storage = plant.of_type("storage")[0].name if plant.of_type("storage") else None
    route_agvs, home_agvs, renamed = [], [], {}
    exits: list[_Exit] = []
    chargers_taken = {a.start_docked for a in plant.agvs if a.start_docked}
    for a in plant.agvs:
        lane = a.start_docked
        if lane is None:
            lane, _depth = lane_depth(plant, (a.start.x, a.start.y), from_mm)
        in_production_lane = lane is not None and plant.stations[lane].type != "charging"
        load = carried.get(a.name) if a.movable and storage is not None else None
        if not a.movable or (lane is not None and not in_production_lane and load is None):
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
        elif in_production_lane or load is not None:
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
    route_plant = replace(plant, agvs=route_agvs)
    tasks = _get_out_tasks(plant, route_plant, exits, storage)
    end = max((t.end for t in tasks), default=0.0)
    offset = float(math.ceil(end + GET_OUT_STAGGER_S)) if tasks else 0.0
    return StartPlan(replace(plant, agvs=home_agvs), route_plant, tasks, offset, renamed)


@dataclass
class _Exit:
    agv: str
    lane: str | None  # the lane it stands in (docked or part-way), if any
    dest: str  # its home: a park place or a charger
    load: Carried | None  # the vessel it carries back into storage first


def _get_out_tasks(plant: Plant, route_plant: Plant, exits: list[_Exit], storage: str | None) -> list[Task]:
    """The get-out moves as schedule tasks. AGVs out on the floor leave first; those in
    lanes back out once the others have gone (one of them may stand at the very mouth a
    lane's AGV backs out to), the storage lane's first; a carrier out on the floor waits
    for all of them when someone stands in the storage lane. A carrier drives to storage,
    puts its vessel down and leaves for its home; the carriers take the storage lane one
    after the other, each only once the one before has backed out and had `clear_s` to get
    away from the mouth."""
    tm = TravelModel(route_plant)
    clear = param(plant, "clear_s")

    storage_taken = any(e.lane == storage for e in exits)

    def order(e: _Exit) -> tuple:
        if e.lane is None:  # a carrier waits for the storage lane to be cleared first
            return (3 if e.load is not None and storage_taken else 0,)
        # In the storage lane, the one part-way (nearer the mouth) backs out first.
        return (1, e.load is not None) if e.lane == storage else (2,)

    tasks: list[Task] = []
    end = lanes_from = storage_free = 0.0
    for n, e in enumerate(sorted(exits, key=order)):
        a = e.agv
        if e.lane is not None and lanes_from == 0.0:
            lanes_from = end
        t = n * GET_OUT_STAGGER_S + lanes_from
        place = f"start:{a}"
        # Docked (the firmware said so), not only part-way down the lane: it puts the
        # vessel down where it stands; one part-way backs out and docks again.
        docked_at_storage = e.load is not None and plant.agv(a).start_docked == storage
        if docked_at_storage:
            place = storage
        elif e.lane is not None:
            d = math.ceil(dock_s(plant, e.lane))
            tasks.append(Task(f"{a}.get_out_undock", None, None, "travel", None, a, t, t + d,
                              {"from": e.lane, "to": e.lane, "undock": True, "get_out": True}))
            t, place = t + d, e.lane
            if e.lane == storage:
                storage_free = max(storage_free, t + clear)
        if e.load is not None:
            dock = 0.0 if docked_at_storage else float(math.ceil(dock_s(plant, storage)))
            w = _window_s(tm, place, storage)
            if not docked_at_storage:
                # Leave late enough to find the storage lane free on arrival (waiting where
                # it stands, not in front of the lane the one before backs out of).
                t = max(t, storage_free - w)
            if w:
                tasks.append(Task(f"{a}.get_out_to_storage", None, None, "travel", None, a, t, t + w,
                                  {"from": place, "to": storage, "get_out": True}))
                t += w
            t = max(t, storage_free) if not docked_at_storage else t
            undock = float(math.ceil(dock_s(plant, storage)))
            op = float(math.ceil(plant.stations[storage].times.get("dropoff", 0.0)))
            tasks.append(Task(f"{a}.get_out_store", e.load.piece, e.load.layer, "store", storage, a,
                              t, t + dock + op + undock,
                              {"dock_s": dock, "op_s": op, "undock_s": undock, "get_out": True,
                               "completes_layer": e.load.completes_layer, "docked_at_start": docked_at_storage}))
            t += dock + op + undock
            storage_free = t + clear
            place = storage
        w = _window_s(tm, place, e.dest)
        tasks.append(Task(f"{a}.get_out", None, None, "travel", None, a, t, t + w,
                          {"from": place, "to": e.dest, "get_out": True}))
        t += w
        if e.dest in plant.stations:
            d = math.ceil(dock_s(plant, e.dest))
            tasks.append(Task(f"{a}.get_out_dock", None, None, "travel", None, a, t, t + d,
                              {"from": e.dest, "to": e.dest, "dock": True, "get_out": True}))
            t += d
        end = max(end, t)
    return tasks


def _window_s(tm: TravelModel, a: str, b: str) -> float:
    return float(math.ceil(tm.window(a, b) * DT - 1e-9))  # grid steps → whole seconds

