"""Battery exchange (Garza et al., Advanced AGV Drive Control in a Pipeless Plant, group project
report, TU Dortmund, April 2015, chapter 6), triggered by telemetry.

When an AGV has put its vessel back into storage (so it carries none and no station works on
it) and its telemetry reports less than the plant's `exchange_below_pct`, the executor
pauses the plant (no AGV starts a new leg; moving ones stop where their reference is; station
operations finish), then:

1. the low AGV undocks from storage and drives to a free charger (path around the other,
   standing AGVs on the planner's roadmap) and docks there;
2. the charged spare undocks from its charger, drives to storage and docks there;
3. the spare takes over the low AGV's role (its remaining plan; the 2015 system "changes the ID"),
   and the plant resumes.
Each drive ends on the approach pose under the same 10 mm / 1° controller as every other
move, so these hand-overs are measured too.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..control import MoveFollower, TimedPath
from ..planning.motion import line, polyline_pieces
from ..planning.roadmap import NoPath, Roadmap, pre_approach
from ..planning.view import planning_plant
from .departure import lane_of, undock_distance
from .dock_sequence import DockSequence, UndockSequence

if TYPE_CHECKING:  # pragma: no cover
    from .executor import Agent, Executor

REST_MM_S = 5.0
SPARE_MIN_PCT = 60.0


def pick_exchange(ex: "Executor", agent: "Agent"):
    """(spare runtime, free charger name) or None."""
    busy = {a.phys.name for a in ex.agents.values() if not a.finished}
    occupied = {rt.docked_at for rt in ex.agvs.values() if rt.docked_at}
    free = [s.name for s in ex.plant.of_type("charging") if s.name not in occupied]
    spares = []
    for rt in ex.agvs.values():
        if rt.name in busy or rt.name in ex.lost or rt is agent.phys:
            continue
        station = rt.docked_at
        if station is None or ex.plant.stations[station].type != "charging":
            continue
        pct = rt.battery_pct
        if pct is None or pct < max(SPARE_MIN_PCT, ex.cfg.exchange_below_pct + 20):
            continue
        if not rt.link_ok(ex._next_ctrl):
            continue
        spares.append(rt)
    if not spares or not free:
        return None
    spares.sort(key=lambda rt: -(rt.battery_pct or 0))
    return spares[0], free[0]


def timed_path_to(plant, rm: Roadmap, start, station_name: str, blockers) -> TimedPath:
    """Rest-to-rest path from `start` (x, y, th) to a station's approach pose, entering straight."""
    st = plant.stations[station_name]
    lim = plant.limits
    pre = pre_approach(st)
    pts = rm.path((start[0], start[1]), pre, blockers)
    pieces = polyline_pieces(pts, start[2], st.approach.theta, lim.speed_mm_s, lim.accel_mm_s2,
                             lim.turn_rate_rad_s, 2 * lim.turn_rate_rad_s)
    pieces.append(line(pre[0], pre[1], st.approach.x, st.approach.y, lim.speed_mm_s, lim.accel_mm_s2,
                       heading=st.approach.theta))
    return _sampled(start, pieces)


def timed_path_to_pose(plant, rm: Roadmap, start, goal, blockers) -> TimedPath:
    """Rest-to-rest path from `start` to the pose `goal` (x, y, th) around `blockers`."""
    lim = plant.limits
    pts = rm.path((start[0], start[1]), (goal[0], goal[1]), blockers)
    pieces = polyline_pieces(pts, start[2], goal[2], lim.speed_mm_s, lim.accel_mm_s2,
                             lim.turn_rate_rad_s, 2 * lim.turn_rate_rad_s)
    return _sampled(start, pieces)


def _sampled(start, pieces) -> TimedPath:
    samples, t0 = [(0.0, start[0], start[1], start[2])], 0.0
    for pc in pieces:
        n = max(1, int(math.ceil(pc.duration / 0.1)))
        for i in range(1, n + 1):
            x, y, th, _, _ = pc.at(pc.duration * i / n)
            samples.append((t0 + pc.duration * i / n, x, y, th))
        t0 += pc.duration
    if len(samples) == 1:  # already there
        samples.append((0.1, start[0], start[1], start[2]))
    return TimedPath(samples)


class Exchange:
    def __init__(self, ex: "Executor", agent: "Agent", spare: "AgvRuntime", charger: str, now: float):
        self.ex, self.agent, self.spare, self.charger = ex, agent, spare, charger
        self.low = agent.phys
        self.low_pct = agent.phys.battery_pct  # the telemetry reading that triggered it
        self.phase = "wait_rest"
        self.started = now
        self.follower: MoveFollower | None = None
        self.seq: DockSequence | UndockSequence | None = None
        self.storage = self.low.docked_at or next(s.name for s in ex.plant.of_type("storage"))
        self.spare_from = spare.docked_at
        self.view = planning_plant(ex.plant)
        self.rm = Roadmap(self.view)

    def _others_at_rest(self) -> bool:
        for a in self.ex.agents.values():
            if a is self.agent or a.phys.name in self.ex.lost:
                continue
            cur = a.current
            if cur is None or cur.state != "running":
                continue
            if cur.kind in ("dock", "undock"):
                return False
            if cur.kind == "move":
                f = a.follower
                if f is not None and f.state != "track":
                    return False  # finishing its approach: let it dock first
                if max(abs(a.phys.limiter.left), abs(a.phys.limiter.right)) > REST_MM_S:
                    return False
        return True

    def _blockers(self, mover: "AgvRuntime", now: float):
        r = self.ex.plant.limits.footprint_mm + 60.0
        out = []
        for rt in self.ex.agvs.values():
            if rt is mover:
                continue
            p = rt.pose(now)
            if p is not None:
                out.append((p[0], p[1], r))
        return out

    def _drive(self, rt: "AgvRuntime", now: float) -> bool:
        pose = rt.pose(now)
        if pose is None:
            return False
        l, r = self.follower.step(now, pose)
        rt.drive(now, l, r)
        if self.follower.done:
            rt.halt(now)
            return True
        return False

    def fail(self, now: float, why: str) -> None:
        self.ex.fail(now, f"battery exchange of {self.low.name} ({self.agent.role}) with "
                           f"{self.spare.name}: {why}")

    def step(self, now: float) -> None:
        ex = self.ex
        j = ex.journal
        if self.phase == "wait_rest":
            if self._others_at_rest():
                self.seq = self._undock(self.low, self.storage, now)
                self.phase = "low_undock"
            return
        if self.phase in ("low_undock", "spare_undock"):
            rt = self.low if self.phase == "low_undock" else self.spare
            self.seq.step(now)
            if not self.seq.done:
                return
            if not self.seq.ok:
                return self.fail(now, f"{rt.name}: {self.seq.error}")
            goal = self.charger if rt is self.low else self.storage
            try:
                path = timed_path_to(self.view, self.rm, rt.pose(now), goal, self._blockers(rt, now))
            except NoPath as exc:
                return self.fail(now, f"no free path for {rt.name} to {goal}: {exc}")
            # The path ends at the lane mouth; the follower's lane approach drives the last
            # straight onto the real approach pose without spinning over the tapes.
            self.follower = MoveFollower(path, rt.limiter, ex.follower_for_link(ex.cfg.follower, rt),
                                         lane=lane_of(ex.plant.stations[goal]))
            self.phase = "low_move" if rt is self.low else "spare_move"
            j.write("event", now, agv=rt.name, code="EXCHANGE_MOVE", to=goal)
            return
        if self.phase in ("low_move", "spare_move"):
            rt = self.low if self.phase == "low_move" else self.spare
            if not self._drive(rt, now):
                return
            station = self.charger if rt is self.low else self.storage
            self._record_handover(rt, station, now)
            self.seq = DockSequence(rt, ex.plant.stations[station], j, now, max_attempts=ex.cfg.max_dock_attempts,
                                    follower_cfg=lambda: ex.follower_for_link(ex.cfg.follower, rt),
                                    on_handover=lambda t, attempt: self._record_handover(rt, station, t, attempt))
            self.phase = "low_dock" if rt is self.low else "spare_dock"
            return
        if self.phase in ("low_dock", "spare_dock"):
            rt = self.low if self.phase == "low_dock" else self.spare
            self.seq.step(now)
            if not self.seq.done:
                return
            if not self.seq.ok:
                return self.fail(now, f"{rt.name}: {self.seq.error}")
            if rt is self.low:
                self.seq = self._undock(self.spare, self.spare_from, now)
                self.phase = "spare_undock"
                return
            # The spare takes over the role.
            self.agent.phys = self.spare
            j.write("agv", now, agv=self.spare.name, role=self.agent.role, state="active",
                    replaces=self.low.name)
            j.write("agv", now, agv=self.low.name, role=None, state="charging", at=self.charger)
            j.write("event", now, agv=self.spare.name, code="EXCHANGE_DONE", low=self.low.name,
                    duration_s=round(now - self.started, 1))
            ex.end_exchange(now, {"role": self.agent.role, "low": self.low.name, "spare": self.spare.name,
                                  "charger": self.charger, "start": self.started, "end": now,
                                  "low_battery": self.low_pct})

    def _undock(self, rt: "AgvRuntime", station: str, now: float) -> UndockSequence:
        """Back out of the whole lane of the station it is docked at."""
        st = self.ex.plant.stations[station]
        return UndockSequence(rt, st, self.ex.journal, now, distance_mm=undock_distance(st),
                              max_attempts=self.ex.cfg.max_dock_attempts)

    def _record_handover(self, rt: "AgvRuntime", station: str, now: float, attempt: int = 1) -> None:
        st = self.ex.plant.stations[station]
        self.ex.record_handover(rt, self.agent.role + "/exchange", station, st.approach, now, attempt)
