"""Random plant states to plan from, as a stopped run can leave a plant: every AGV docked in
a lane, part-way down a lane's tape, somewhere on the floor between waypoints, at a charger
or at home; vessels on AGVs at every stage of their layer (just picked up, part-filled,
filled, mixed) and pieces with some layers finished. Used by the tests and `pipeless bench
states` to plan (planning/start_state.py) from states nobody wrote by hand.

A drawn state is one a run could have stopped in: AGVs at least the separation (plus a
margin) apart, at most one docked per lane, a vessel only on an AGV that gets work, and
only in the first unfinished layer of its piece.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

from ..model.plant import Plant, Pose
from .recipe import Piece, Recipe
from .roadmap import Roadmap
from .schedule import layer_fills, select_agvs
from .start_state import Carried
from .view import planning_view

PLACES = ("home", "docked", "lane", "floor", "charger")
SPACING_MM = 60.0  # drawn AGVs stand at least the separation plus this apart
TRIES = 200  # draws of one AGV's place before it stays at home


@dataclass
class DrawnState:
    plant: Plant  # AGVs where they stand (start poses, start_docked)
    recipe: Recipe  # what is left to do (finished layers and the carried ones left out)
    carried: dict[str, Carried]
    places: dict[str, str]  # agv -> which kind of place it was drawn at (PLACES)
    finishing: set  # (piece, layer) the carriers finish

    def describe(self) -> str:
        load = {a: f"{c.piece}.L{c.layer}:{'mixed' if c.completes_layer else len(c.fills_left or ())}"
                for a, c in self.carried.items()}
        return f"places {self.places} carried {load} left {[(p.name, len(p.layers)) for p in self.recipe.pieces]}"


def draw_state(plant: Plant, recipe: Recipe, rng: random.Random, agvs=None) -> DrawnState:
    """One random state of `plant` (the plant file's, not the planning view) for `recipe`,
    with the AGVs `agvs` (as schedule.select_agvs takes it) getting work."""
    lim = plant.limits
    sep = lim.footprint_mm + lim.safety_margin_mm + SPACING_MM
    view = planning_view(plant)
    rm = Roadmap(view)
    free_nodes = [(float(rm.X[i, j]), float(rm.Y[i, j])) for i, j in zip(*rm.free.nonzero())]
    working = select_agvs(plant, agvs)
    taken_lanes: set[str] = set()
    placed: dict[str, tuple[float, float]] = {}
    agvs_out, places = [], {}
    for a in plant.agvs:
        if not a.movable:  # where the plant file says it is
            agvs_out.append(a)
            places[a.name] = "fixed"
            placed[a.name] = _xy(plant, a)
            continue
        for _ in range(TRIES):
            kind = rng.choice(PLACES)
            b = _place(plant, view, rm, a, kind, rng, free_nodes, taken_lanes)
            if b is None:
                continue
            xy = _xy(plant, b)
            if all(math.hypot(xy[0] - q[0], xy[1] - q[1]) >= sep for q in placed.values()):
                break
        else:
            b, kind = a, "home"
            xy = _xy(plant, b)
        if b.start_docked:
            taken_lanes.add(b.start_docked)
        placed[a.name] = xy
        agvs_out.append(b)
        places[a.name] = kind
    drawn = replace(plant, agvs=agvs_out)
    carried, pieces, finishing = _vessels(drawn, recipe, rng, [n for n in working])
    return DrawnState(drawn, Recipe(recipe.name, pieces, recipe.source, {}), carried, places, finishing)


def _xy(plant: Plant, a) -> tuple[float, float]:
    p = plant.start_pose(a)
    return p.x, p.y


def _place(plant: Plant, view: Plant, rm: Roadmap, a, kind: str, rng: random.Random, free_nodes, taken_lanes):
    """The AGV `a` at a random place of `kind`, or None if there is none free."""
    if kind == "home":
        home = a.park or a.start
        return replace(a, start=home, start_docked=None) if a.start_docked is None or a.park else a
    lanes = [s for s in plant.stations.values() if s.name not in taken_lanes and
             (s.type == "charging") == (kind == "charger")]
    if kind in ("docked", "charger"):
        if not lanes:
            return None
        return replace(a, start_docked=rng.choice(lanes).name)
    if kind == "lane":
        lanes = [s for s in lanes if s.type != "charging"]
        if not lanes:
            return None
        st = rng.choice(lanes)
        # Part-way down the tape: beyond the approach pose, short of the end stop.
        p = st.approach.offset(rng.uniform(60.0, max(60.0, st.lane_mm - 60.0)))
        return replace(a, start=Pose(p.x, p.y, st.approach.theta + rng.choice((0.0, 0.0, math.pi))),
                       start_docked=None)
    # On the floor, between the roadmap's waypoints, any heading.
    x, y = rng.choice(free_nodes)
    x, y = x + rng.uniform(-40.0, 40.0), y + rng.uniform(-40.0, 40.0)
    if not rm.point_ok(x, y, ()):
        return None
    return replace(a, start=Pose(x, y, rng.uniform(-math.pi, math.pi)), start_docked=None)


def _vessels(plant: Plant, recipe: Recipe, rng: random.Random, working: list[str]):
    """Finished layers per piece and vessels on working AGVs at random stages."""
    pieces, carried, finishing = [], {}, set()
    carriers = list(working)
    rng.shuffle(carriers)
    for piece in recipe.pieces:
        done = rng.randint(0, len(piece.layers) - 1) if rng.random() < 0.5 else 0
        left = piece.layers[done:]
        if carriers and rng.random() < 0.5:
            agv = carriers.pop()
            fills = layer_fills(plant, left[0].colours)
            stage = rng.choice(("picked", "part", "filled", "mixed"))
            if stage == "mixed":
                c = Carried(piece.name, done, True)
            else:
                keep = {"picked": len(fills), "part": rng.randint(0, len(fills)), "filled": 0}[stage]
                c = Carried(piece.name, done, False, tuple(fills[len(fills) - keep:]))
            carried[agv] = c
            finishing.add((piece.name, done))
            left = left[1:]
        if left:
            pieces.append(Piece(piece.name, tuple(left)))
    return carried, pieces, finishing
