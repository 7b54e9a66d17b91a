"""The plant as the planner sees it — the same view for `pipeless plan`, `bench plan` and
`pipeless run` (plan.make_plan applies it; applying it twice changes nothing).

* Tape guards. The Create's cliff sensors sit up to ~155 mm from its centre (front-left/
  right at 147 mm ahead, ±48 mm). Black dock tape under a cliff sensor looks like a cliff,
  and in Safe mode the Create then stops and drops to Passive. The roadmap keeps AGV
  centres out of each dock lane's capsule, but the tapes start 100 mm *outside* the
  approach pose, so a path that sweeps past a lane mouth can put a sensor on the tape.
  Small obstacle squares just outside each tape keep every planned path's centre ≥ ~175 mm
  from them, so no sensor reaches a tape from the side; the lane mouth stays open for the
  straight entry.
* Hand-overs: a station is free for the next AGV at least HANDOVER_MIN_S (planning
  parameter clear_s) after the previous one undocked (below).
* Lane mouths. Every approach pose moves MOUTH_MM further out of its lane (and the lane
  that much longer). A Create turning in place on the real approach pose sweeps its front
  cliff sensors over the tape ends; so planned moves start and end at this outer *mouth*
  pose, where turning is safe; the executor drives the last straight MOUTH_MM onto the
  real approach pose, hands over to firmware docking there, and undocks back out to the
  mouth. The planner reserves the whole longer lane for the AGV, so this stays inside
  what it planned.
"""

from __future__ import annotations

from dataclasses import fields, replace

from ..model.plant import CREATE_RADIUS_MM, Plant, PlanningView
from .travel import param

GUARD_STEP_MM = 60.0
GUARD_HALF_MM = 2.0
GUARD_OUTSIDE_MM = 60.0  # guards run this far outside each tape, so the lane mouth stays open
MOUTH_MM = 300.0  # planned approach poses lie this far outside the real ones
# A station hand-over on the view: the AGV leaving turns in place on the mouth and drives
# clear by footprint + margin, then the next one drives onto the mouth from at least that
# far and turns in place onto the lane heading. With the default plant's limits that needs
# ~12 s in the best geometry and more where both use one side of the mouth; with 15 s the
# router could not time 24 of 40 random 4-AGV instances at the first attempt (bench plan
# --seed 2026), so the view gives each hand-over at least this long.
HANDOVER_MIN_S = 25.0


def tape_guards(plant: Plant) -> list[tuple[float, float, float, float]]:
    """Points beside each tape (outside it), from just before its outer end to the end stop."""
    out = []
    for st in plant.stations.values():
        lateral = st.tape_offset_mm + GUARD_OUTSIDE_MM
        start, end = -160.0, st.lane_mm + CREATE_RADIUS_MM
        n = max(1, int((end - start) // GUARD_STEP_MM))
        for side in (+1, -1):
            for i in range(n + 1):
                p = st.approach.offset(start + (end - start) * i / n, side * lateral)
                out.append((p.x - GUARD_HALF_MM, p.x + GUARD_HALF_MM, p.y - GUARD_HALF_MM, p.y + GUARD_HALF_MM))
    return out


def is_view(plant: Plant) -> bool:
    return isinstance(plant, PlanningView)


def planning_view(plant: Plant) -> PlanningView:
    """Tape guards and lane mouths (above); idempotent."""
    if isinstance(plant, PlanningView):
        return plant
    stations = {name: replace(st, approach=st.approach.offset(-MOUTH_MM), lane_mm=st.lane_mm + MOUTH_MM)
                for name, st in plant.stations.items()}
    planning = {**plant.planning, "clear_s": max(param(plant, "clear_s"), HANDOVER_MIN_S)}
    base = {f.name: getattr(plant, f.name) for f in fields(Plant)}
    base.update(obstacles=list(plant.obstacles) + tape_guards(plant), stations=stations, planning=planning)
    return PlanningView(**base, mouth_mm=MOUTH_MM)


def planning_plant(plant: Plant) -> PlanningView:
    """What `pipeless run` plans on: the planning view with every battery full (exchanges
    are decided from telemetry at run time)."""
    view = planning_view(plant)
    return replace(view, agvs=[replace(a, battery_pct=100.0) for a in view.agvs])
