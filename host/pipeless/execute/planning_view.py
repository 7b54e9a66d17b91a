"""The plant as the executor hands it to the planner: tape guards added as obstacles.

The Create's cliff sensors sit up to ~155 mm from its centre (front-left/right at 147 mm
ahead, ±48 mm). Black dock tape under a cliff sensor looks like a cliff, and in Safe mode
the Create then stops and drops to Passive. The roadmap keeps AGV centres out of each dock
lane's capsule, but the tapes start 100 mm *outside* the approach pose, so a path that
sweeps past a lane mouth can put a sensor on the tape. Small obstacle squares just
outside each tape keep every planned path's centre ≥ ~175 mm from them, so no sensor reaches
a tape from the side; the lane mouth itself stays open for the straight entry.
"""

from __future__ import annotations

from dataclasses import replace

from ..planning.plant import Plant

GUARD_STEP_MM = 60.0
GUARD_HALF_MM = 2.0


GUARD_OUTSIDE_MM = 60.0  # guards run this far outside each tape, so the lane mouth stays open


def tape_guards(plant: Plant) -> list[tuple[float, float, float, float]]:
    """Points beside each tape (outside it), from just before its outer end to the end stop."""
    out = []
    for st in plant.stations.values():
        lateral = st.tape_offset_mm + GUARD_OUTSIDE_MM
        start, end = -160.0, st.lane_mm + 165.0
        n = max(1, int((end - start) // GUARD_STEP_MM))
        for side in (+1, -1):
            for i in range(n + 1):
                p = st.approach.offset(start + (end - start) * i / n, side * lateral)
                out.append((p.x - GUARD_HALF_MM, p.x + GUARD_HALF_MM, p.y - GUARD_HALF_MM, p.y + GUARD_HALF_MM))
    return out


MOUTH_MM = 300.0  # planned approach poses lie this far outside the real ones


def planning_plant(plant: Plant) -> Plant:
    """The plant as the planner should see it:

    * batteries full (exchanges are decided from telemetry at run time);
    * tape guards (above);
    * every approach pose MOUTH_MM further out of its lane (and the lane that much longer).
      The dock tapes begin 100 mm outside the real approach pose, and a Create turning in
      place there sweeps its front cliff sensors (~155 mm from its centre) over them: Safe
      mode takes that for a cliff and stops. So planned moves start and end at this outer
      *mouth* pose, where turning is safe; the executor drives the last straight MOUTH_MM
      onto the real approach pose, hands over to firmware docking there, and undocks back
      out to the mouth. The planner reserves the whole longer lane for the AGV, so this
      stays inside what it planned.
    """
    stations = {name: replace(st, approach=st.approach.offset(-MOUTH_MM), lane_mm=st.lane_mm + MOUTH_MM)
                for name, st in plant.stations.items()}
    return replace(plant, agvs=[replace(a, battery_pct=100.0) for a in plant.agvs],
                   obstacles=list(plant.obstacles) + tape_guards(plant), stations=stations)
