"""The physical limit of a run: the shortest makespan the recipe could have on this plant and
fleet if every transit took the fastest physically possible drive and a station were free
for the next AGV as soon as the last one could physically be out of its way.

It is the same scheduling problem as the plan's (schedule.py, same recipe, AGVs, stations,
operation and hardening times, the same planning view of lane mouths and tape guards) with:
* transits at fastest.fastest_s along the same roadmap paths (arcs at the corners, turning
  while moving) instead of rotate–translate–rotate padded by travel_slack and
  travel_extra_s;
* the hand-over time clear_s at fastest.leave_s(footprint): from rest, the leaving AGV
  needs that long just to move one footprint out of the lane mouth the next one drives onto;
* docking and undocking as the executor and the firmware do them at best (fastest_dock_s):
  docking is the lane mouth straight at the speed and acceleration limits, then the
  firmware's DOCK from rest into the lane at its docking speed (it follows the tapes and
  stops at the end stop); undocking is one straight reverse from the end stop to the mouth
  at the speed and acceleration limits (the shortest lane of the plant, so one value
  serves every station). The scheduler has one time for both, so the limit schedules both
  at the shorter (undocking) and adds the rest of the docking time to the station
  operation every dock is followed by (pick-up from outside, drop-off, fill, mix; not the
  pick-up of an AGV that stayed docked): each visit, and when its operation ends, stays
  exactly as long as the two times would make it.
Each of these is rounded *down* to the scheduler's whole seconds, so the result stays a
lower bound. CP-SAT either proves the optimum of that problem within the time limit
(kind "optimum") or the limit is its best bound (kind "bound", weaker). A run planned from
the plant's state (resumed, or AGVs in lanes) has kind "from_state" (physical_limit). Battery exchanges
are left out (they only add time); so are routing conflicts between AGVs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..model.plant import Plant, PlanningView
from ..model.timebase import SCHEDULE_DT
from .fastest import fastest_s, leave_s, polyline_of
from .motion import Ramp
from .recipe import Recipe
from .roadmap import place_pose
from .schedule import schedule
from .start_state import start_from_state, starts_in_a_work_lane
from .travel import DT, TravelModel, param, transit_pieces

_PER = int(round(SCHEDULE_DT / DT))


def _floor_s(seconds: float) -> int:
    """Whole scheduler steps, rounded down (a float error of 1e-9 is not a step short)."""
    return int(math.floor(seconds / SCHEDULE_DT + 1e-9))


class FastestTravel(TravelModel):
    """Transit windows at the fastest physical drive, rounded down to whole scheduler steps."""

    def __init__(self, plant: Plant, reuse: TravelModel | None = None):
        super().__init__(plant, reuse)
        self._fastest: dict[tuple[str, str], float] = {}

    def nominal_s(self, a: str, b: str) -> float:
        if a == b:
            return 0.0
        if self.plant.travel_times:
            return super().nominal_s(a, b)  # an abstract plant: its matrix is all there is
        key = (a, b)
        if key not in self._fastest:
            pieces = transit_pieces(self.plant, self.rm, a, b)
            self._fastest[key] = fastest_s(polyline_of(pieces), place_pose(self.plant, a).theta,
                                           place_pose(self.plant, b).theta, self.plant.limits)
        return self._fastest[key]

    def window(self, a: str, b: str) -> int:
        if a == b:
            return 0
        return _PER * _floor_s(self.nominal_s(a, b))


# The firmware's DOCK starts at this speed and ramps up from it (pl_core.c dock_read).
FIRMWARE_DOCK_START_MM_S = 20.0


def firmware_dock_s(lane_mm: float, speed: float, accel: float) -> float:
    """The firmware's DOCK over `lane_mm` from rest: from its start speed up to `speed` at the
    acceleration limit, on at that speed until the end stop (where it stops at once)."""
    v0 = min(FIRMWARE_DOCK_START_MM_S, speed)
    ramp_mm = (speed * speed - v0 * v0) / (2.0 * accel)
    if lane_mm <= ramp_mm:
        return (math.sqrt(v0 * v0 + 2.0 * accel * lane_mm) - v0) / accel
    return (speed - v0) / accel + (lane_mm - ramp_mm) / speed


def fastest_dock_s(plant: Plant, which: str) -> float:
    """Docking (`which` "dock") or undocking ("undock") at its fastest, at the shortest lane
    of the plant (module docstring). On the planning view a station's lane_mm includes the
    lane mouth."""
    lim = plant.limits
    mouth = plant.mouth_mm if isinstance(plant, PlanningView) else 0.0
    speed = min(param(plant, "dock_speed_mm_s"), lim.speed_mm_s)
    best = math.inf
    for st in plant.stations.values():
        dock = (Ramp(mouth, lim.speed_mm_s, lim.accel_mm_s2).duration
                + firmware_dock_s(max(0.0, st.lane_mm - mouth), speed, lim.accel_mm_s2))
        undock = Ramp(st.lane_mm, lim.speed_mm_s, lim.accel_mm_s2).duration
        best = min(best, dock if which == "dock" else undock)
    return best


# The operation that follows a dock, per station type: the time it gets the rest of the
# docking added to (an AGV that stayed docked at storage picks up with `pickup_docked`).
AFTER_DOCK = {"storage": ("pickup", "dropoff"), "filling": ("settle",), "mixing": ("mix",)}


def limit_plant(plant: Plant) -> Plant:
    """The plant with the limit's hand-over and docking times (module docstring)."""
    dock, undock = fastest_dock_s(plant, "dock"), fastest_dock_s(plant, "undock")
    both = min(_floor_s(dock), _floor_s(undock))
    rest = _floor_s(dock) - both
    stations = plant.stations
    if rest > 0:
        stations = {name: replace(st, times={k: v + rest if k in AFTER_DOCK.get(st.type, ()) else v
                                             for k, v in _with_keys(st.times, AFTER_DOCK.get(st.type, ())).items()})
                    for name, st in plant.stations.items()}
    planning = {**plant.planning, "clear_s": float(_floor_s(leave_s(plant.limits.footprint_mm, plant.limits))),
                "dock_s": float(both)}
    return replace(plant, planning=planning, stations=stations)


def _with_keys(times: dict, keys) -> dict:
    """times with every key of `keys` present (an absent `settle` is 0 s)."""
    return {**{k: 0.0 for k in keys}, **times}


@dataclass
class Limit:
    limit_s: float     # the proven optimum, or CP-SAT's best bound
    kind: str          # "optimum" | "bound"
    best_s: float      # the best schedule found for the limit problem (= limit_s when proven)
    clear_s: float
    dock_s: float      # docking, mouth to end stop
    undock_s: float    # undocking, end stop to mouth
    solve_s: float
    get_out_s: float = 0.0  # kind "from_state": the get-out part before the recipe starts
    recipe_proven: bool = True  # kind "from_state": the recipe's part is a proven optimum (else its bound)

    def to_dict(self) -> dict:
        d = {"limit_s": self.limit_s, "kind": self.kind, "best_s": self.best_s,
             "clear_s": self.clear_s, "dock_s": self.dock_s, "undock_s": self.undock_s, "solve_s": round(self.solve_s, 2)}
        if self.kind == "from_state":
            d.update(get_out_s=self.get_out_s, recipe_proven=self.recipe_proven)
        return d


def physical_limit(recipe: Recipe, plant: Plant, time_limit_s: float = 10.0, agvs=None,
                   from_state: bool = False, carried: dict | None = None) -> Limit:
    """The limit of the recipe on `plant` (pass the plant the run plans on, its planning view).

    from_state (a resumed run, or AGVs that start in lanes the recipe works in): the plan
    gets the AGVs out of the way first (start_state.py; `carried`: the vessels whose layers
    go on), then does the recipe from their homes. The limit of that is the same sequence
    at the limit's times — the get-out moves, their layers' remaining steps and docking at
    the fastest drive, none of them staggered — and the recipe's limit from the homes after
    it (kind "from_state"; `get_out_s` says how long the first part is). It bounds plans
    that finish the get-out before the recipe starts, as `pipeless run` plans; one that
    overlapped the two could be faster."""
    p = limit_plant(plant)
    get_out_s, home = 0.0, p
    from_state = from_state or starts_in_a_work_lane(p)
    if from_state:
        start = start_from_state(p, carried, travel=FastestTravel, stagger_s=0.0)
        get_out_s, home = start.offset_s, start.home
    if recipe.pieces:
        sched = schedule(recipe, home, time_limit_s=time_limit_s, agvs=agvs, travel=FastestTravel(home))
        proven, best, bound, solve_s = sched.proven_optimal, sched.makespan, sched.lower_bound, sched.solve_s
    else:
        proven, best, bound, solve_s = True, 0.0, 0.0, 0.0
    kind = "from_state" if from_state else "optimum" if proven else "bound"
    return Limit(limit_s=float(get_out_s + (best if proven else bound)),
                 kind=kind, best_s=float(get_out_s + best),
                 clear_s=p.planning["clear_s"], dock_s=float(_floor_s(fastest_dock_s(plant, "dock"))),
                 undock_s=float(_floor_s(fastest_dock_s(plant, "undock"))), solve_s=solve_s,
                 get_out_s=get_out_s, recipe_proven=proven)
