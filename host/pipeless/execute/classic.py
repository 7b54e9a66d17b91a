"""`--strategy classic`: the same plan executed the way the 2015 system did (seed ch. 3.5, 4, 7).

* Time-based: every action starts by the *plan clock*, not on events — at its planned start
  stretched by a fixed safety factor (the seed's "large amount of wait time"), and never
  before the AGV's previous action is over. Station operations therefore wait for their
  slot even when the AGV docked early, and an AGV leaves a station at its slot's end.
* Moves are rotate–translate–rotate over the corner points of the planned path, driven
  by the seed's P controller (rotation gain 4e-4, translation gain 15e-3, done within 2° and
  7 cm) on the camera/odometry estimate — no trajectory following.
* Plant-wide pause: while any AGV rotates, every translating AGV stops and the plan clock
  stands still (the 2015 router assumed rotations take no time).
* The seed synchronised AGVs by running groups of moves one after the other; our plans
  have no groups, so the router's dependency graph stands in for that synchronisation,
  coarsely: an AGV waits at a corner point instead of at the exact waypoint.
Docking, undocking and the station sequences are the same firmware and PLC operations.
"""

from __future__ import annotations

import math

from ..control import ClassicController
from ..control.geometry import wrap
from .actions import Action
from .executor import Agent, Executor
from .planning_view import MOUTH_MM

SAFETY_STRETCH = 1.3   # planned times × this (fixed margins, seed §8 "large amount of wait time")
SAFETY_GAP_S = 5.0     # plus this per action


def corner_points(action: Action) -> tuple[list[tuple[float, float]], list[int]]:
    """The planned path's vertices (where its direction changes, and its end), each with the
    index of the route waypoint it corresponds to (for the dependency graph)."""
    pts = [(p[0], p[1]) for p in action.path.poses]
    s_of = action.path.s
    out: list[tuple[tuple[float, float], float]] = []
    last_dir = None
    for i, (a, b) in enumerate(zip(pts, pts[1:])):
        dx, dy = b[0] - a[0], b[1] - a[1]
        if math.hypot(dx, dy) < 1.0:
            continue
        d = math.atan2(dy, dx)
        if last_dir is not None and abs(wrap(d - last_dir)) > math.radians(3):
            out.append((a, s_of[i]))
        last_dir = d
    out.append((pts[-1], s_of[-1]))
    pruned: list[tuple[tuple[float, float], float]] = []
    for p, s in out:
        if not pruned or math.hypot(p[0] - pruned[-1][0][0], p[1] - pruned[-1][0][1]) > 80.0:
            pruned.append((p, s))
    corners = [p for p, _ in pruned]
    wps = []
    for _, s in pruned:
        k = max([i for i, ws in enumerate(action.waypoint_s) if ws <= s + 1e-6], default=0)
        wps.append(k)
    return corners, wps


class ClassicExecutor(Executor):
    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        self.plan_clock = 0.0
        self._last_step: float | None = None
        self.rotation_pause_s = 0.0

    def step(self, now: float) -> None:
        if self._last_step is not None and not self.done:
            dt = now - self._last_step
            if self._rotating():
                self.rotation_pause_s += dt
            else:
                self.plan_clock += dt
        self._last_step = now
        super().step(now)

    def _rotating(self) -> bool:
        for a in self.agents.values():
            c = a.follower
            if isinstance(c, ClassicController) and c.rotating and not c.done and not a.held:
                return True
        return False

    def _handover_pose(self, st):
        m = st.approach.offset(-MOUTH_MM)
        return (m.x, m.y, m.theta)

    def _dock_max(self, st) -> float:
        return st.lane_mm + MOUTH_MM + 200

    def _reached(self, role: str, leg_index: int, k: int) -> bool:
        agent = self.agents.get(role)
        a = agent.by_leg.get(leg_index) if agent else None
        if a is None or a.state != "running" or a.kind != "move" or not isinstance(agent.follower, ClassicController):
            return super()._reached(role, leg_index, k)
        c = agent.follower
        if c.done:
            return True
        k = min(k, len(a.waypoint_s) - 1)
        return getattr(agent, "classic_s", 0.0) >= a.waypoint_s[k] - self.cfg.reached_tol_mm

    def _can_start(self, agent: Agent, a: Action, now: float) -> str:
        why = ""
        if self.paused_by is not None and self.paused_by != agent.role and a.kind != "op":
            return f"plant paused for the battery exchange of {self.paused_by}"
        unmet = [d for d in self._unmet(a) if d.waypoint == 0]
        if unmet:
            return f"{unmet[0].agv} to pass waypoint {unmet[0].reached} of its leg {unmet[0].leg}"
        why = self._after_met(a)
        if why:
            return why
        slot = a.planned_start * SAFETY_STRETCH + SAFETY_GAP_S
        if self.plan_clock < slot:
            return f"its time slot at plan time {slot:.0f} s"
        if a.kind == "op" and a.op == "pickup" and a.layer:
            t_store = self.store_done_at.get((a.piece, a.layer - 1))
            if t_store is None and (a.piece, a.layer - 1) not in self.layers_done:
                return f"layer {a.layer - 1} of {a.piece} back in storage"
            if t_store is not None and now < t_store + self.plant.hardening_s:
                return "hardening"
        return ""

    def _start(self, agent: Agent, a: Action, now: float) -> None:
        if a.kind != "move":
            return super()._start(agent, a, now)
        a.state, a.started_at = "running", now
        phys = agent.phys
        pts, wps = corner_points(a)
        final = None
        if a.station in self.plant.stations:
            # As in 2015, the P controller brings the AGV in front of the lane (~50 cm out)
            # and the firmware's line-following docking takes it from there.
            final = self.plant.stations[a.station].approach.theta
        agent.follower = ClassicController(pts, final, phys.limiter, self.plant.limits.speed_mm_s)
        agent.corner_wps = wps
        agent.classic_s = 0.0
        self.journal.write("task_start", now, task=f"{agent.role}.leg{a.leg_index}", kind="move",
                           agv=phys.name, role=agent.role, station=a.station, strategy="classic")

    def _run_move(self, agent: Agent, a: Action, now: float) -> None:
        phys = agent.phys
        c = agent.follower
        pose = phys.pose(now)
        if pose is None or phys.est.stale(now):
            phys.halt(now)
            return
        # The seed synchronised its groups of moves; here the same role is played by the
        # dependency graph: a translation stops short of a waypoint that may not be left yet
        # (turning on the spot is always allowed).
        agent.classic_s = max(agent.classic_s, a.path.nearest_s(pose, agent.classic_s))
        unmet = self._unmet(a)
        if unmet and not c.done and c.phase == "translate":
            j = min(d.waypoint for d in unmet)
            i = min(c.index, len(agent.corner_wps) - 1)
            if agent.corner_wps[i] > j:
                wp = a.path.sample(a.waypoint_t[j]).pose
                prev = c.waypoints[i - 1] if i > 0 else (a.path.start[0], a.path.start[1])
                tgt = c.waypoints[i]
                dx, dy = tgt[0] - prev[0], tgt[1] - prev[1]
                L = math.hypot(dx, dy) or 1.0
                along_robot = ((pose[0] - prev[0]) * dx + (pose[1] - prev[1]) * dy) / L
                along_hold = ((wp[0] - prev[0]) * dx + (wp[1] - prev[1]) * dy) / L
                if along_robot >= along_hold - 40.0:
                    phys.halt(now)
                    agent.held = True
                    return
        # Plant-wide pause: a translating AGV stands still while any AGV rotates.
        if not c.rotating and self._rotating():
            phys.halt(now)
            agent.held = True
            return
        agent.held = False
        left, right = c.step(now, pose)
        agent.classic_s = max(getattr(agent, "classic_s", 0.0), a.path.nearest_s(pose, getattr(agent, "classic_s", 0.0)))
        phys.drive(now, left, right)
        if c.done:
            phys.halt(now)
            self._finish(agent, a, now)
