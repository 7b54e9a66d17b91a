"""Resuming an interrupted run: bring every vessel that is on an AGV back into storage.

When a run stops mid-layer (Ctrl-C, crash, power cut), some AGVs carry vessels, possibly
docked at a station or half-way into a lane. Before the rest is planned, each such AGV in
turn (the others stand still) backs out of any lane, drives to storage around the standing
AGVs, docks and puts its vessel down; when another carrier comes after it, it then backs out
and drives to its park pose, clearing the storage lane. A layer whose mixing had finished is then complete
(layer_done); otherwise its remaining steps are planned again, and the steps already done
before the interruption (fills) are skipped when the new plan reaches them, so no vessel is
lost and no station step is done twice.
"""

from __future__ import annotations

import math

from ..control import MoveFollower
from ..planning.roadmap import NoPath, Roadmap
from ..stations import StationRun, build_steps
from ..stations.base import OpStatus
from .departure import lane_of
from .dock_sequence import DockSequence, UndockSequence
from .exchange import timed_path_to, timed_path_to_pose
from ..planning.start_state import lane_depth
from ..planning.view import MOUTH_MM, planning_plant


class Recovery:
    """Step-driven; `done` when every carried vessel is back in storage (or `error`)."""

    def __init__(self, plant, agvs: dict, carried: dict[str, str], slots: dict[str, int], driver,
                 journal, follower_cfg, positions=None) -> None:
        self.plant = plant
        self.agvs = agvs
        # (agv, piece); first (agv, None) for every other AGV, which leaves the storage lane
        # if it stands in it
        self.queue = [(a, None) for a in agvs if a not in carried] + list(carried.items()) if carried else []
        self.slots = slots
        self.driver = driver
        self.journal = journal
        self.cfg = follower_cfg
        self.positions = positions
        self.view = planning_plant(plant)
        self.rm = Roadmap(self.view)
        self.storage = plant.of_type("storage")[0]
        self.phase = "next"
        self.cur = None
        self.seq: DockSequence | UndockSequence | None = None
        self.follower = None
        self.run = None
        self.stored: list[str] = []
        self.error = ""
        self.done = not self.queue
        self._ordered = False

    def _in_storage_lane(self, name: str, now: float) -> bool:
        pose = self.agvs[name].pose(now)
        return pose is not None and lane_depth(self.plant, pose, -0.5 * MOUTH_MM)[0] == self.storage.name

    def _in_storage_way(self, name: str, now: float) -> bool:
        """In the storage lane or closer to its mouth's approach than two AGVs may come."""
        pose = self.agvs[name].pose(now)
        if pose is None:
            return False
        lim = self.plant.limits
        a = self.storage.approach.offset(-MOUTH_MM - 200.0)
        d = self.storage.docked_pose
        dx, dy = d.x - a.x, d.y - a.y
        f = max(0.0, min(1.0, ((pose[0] - a.x) * dx + (pose[1] - a.y) * dy) / (dx * dx + dy * dy)))
        return math.hypot(pose[0] - (a.x + f * dx), pose[1] - (a.y + f * dy)) < lim.footprint_mm + lim.safety_margin_mm

    def _home(self, name: str):
        """Where an AGV waits out of the way: its park pose, else its start pose (x, y, th)."""
        spec = self.plant.agv(name)
        pose = spec.park or (None if spec.start_docked else spec.start)
        return None if pose is None else (pose.x, pose.y, pose.theta)

    def _blockers(self, mover, now):
        r = self.plant.limits.footprint_mm + 60.0
        return [(p[0], p[1], r) for rt in self.agvs.values() if rt is not mover and (p := rt.pose(now))]

    def _sequence_done(self, rt, now: float, what: str) -> bool:
        """Step the dock or undock in progress; True once it succeeded, a failed one ends
        the recovery with why."""
        self.seq.step(now)
        if not self.seq.done:
            return False
        if not self.seq.ok:
            self.error = f"recovery: {rt.name} could not {what} ({self.seq.error})"
            self.done = True
            return False
        return True

    def step(self, now: float) -> None:
        if self.done:
            return
        if self.phase == "next":
            self._next(now)
            return
        self.PHASES[self.phase](self, self.agvs[self.cur[0]], now)

    def _next(self, now: float) -> None:
        """Take the next AGV of the queue: a carrier starts its way to storage (backing out of
        a lane first), any other only clears the storage lane and its mouth."""
        if not self.queue:
            self.done = True
            return
        if not self._ordered:
            # A carrier that stands in the storage lane stores first: no other can dock
            # there before it has left.
            self._ordered = True
            self.queue.sort(key=lambda item: (item[1] is not None, not self._in_storage_lane(item[0], now)))
        self.cur = self.queue.pop(0)
        rt = self.agvs[self.cur[0]]
        pose = rt.pose(now)
        if pose is None:
            self.queue.insert(0, self.cur)
            return
        if self.cur[1] is None:
            # Not a carrier: it only clears the storage lane and its mouth for the carriers.
            if self._in_storage_way(rt.name, now) and self._home(rt.name) is not None:
                self.journal.write("event", now, agv=rt.name, code="RECOVERY_CLEAR", lane=self.storage.name)
                if lane_depth(self.plant, pose, -0.5 * MOUTH_MM)[0] == self.storage.name:
                    self.seq = UndockSequence(rt, self.storage, self.journal, now)
                    self.phase = "leave"
                else:
                    self.phase = "away"
            return
        station, depth = lane_depth(self.plant, pose, -0.5 * MOUTH_MM)
        self.journal.write("event", now, agv=rt.name, code="RECOVERY_START", piece=self.cur[1],
                           lane=station, depth_mm=round(depth, 1))
        if station == self.storage.name and depth > self.storage.lane_mm - 40:
            self.phase = "store"  # already docked at storage
            return
        if station is not None:
            self.seq = UndockSequence(rt, self.plant.stations[station], self.journal, now,
                                      distance_mm=max(50.0, depth + MOUTH_MM))
            self.phase = "undock"
        else:
            self.phase = "route"

    def _undock(self, rt, now: float) -> None:
        """Backing out of the lane it stood in."""
        if self._sequence_done(rt, now, "back out of its lane"):
            self.phase = "route"

    def _route(self, rt, now: float) -> None:
        """A path to storage around the standing AGVs."""
        pose = rt.pose(now)
        try:
            path = timed_path_to(self.view, self.rm, pose, self.storage.name, self._blockers(rt, now))
        except NoPath as exc:
            self.error = f"recovery: no path for {rt.name} to storage: {exc}"
            self.done = True
            return
        self.follower = MoveFollower(path, rt.limiter, self.cfg, lane=lane_of(self.storage))
        self.phase = "drive"

    def _drive(self, rt, now: float) -> None:
        """Driving to storage; at its approach pose, dock."""
        pose = rt.pose(now)
        if pose is None:
            return
        rt.drive(now, *self.follower.step(now, pose))
        if self.follower.done:
            rt.halt(now)
            self.seq = DockSequence(rt, self.storage, self.journal, now, follower_cfg=lambda: self.cfg)
            self.phase = "dock"

    def _dock(self, rt, now: float) -> None:
        """Docking at storage."""
        if self._sequence_done(rt, now, "dock at storage"):
            self.phase = "store"

    def _store(self, rt, now: float) -> None:
        """The storage's drop-off of the vessel; the next carrier needs the lane: back out."""
        if self.run is None:
            steps = build_steps(self.storage, "dropoff", slot=self.slots.get(self.cur[1], 1),
                                positions=self.positions)
            self.run = StationRun(self.storage.name, "dropoff", steps, self.driver)
            self.run.start(now)
            return
        res = self.run.poll(now)
        if res.status is OpStatus.FAILED:
            self.error = f"recovery: {res.error}"
            self.done = True
            return
        if res.status is OpStatus.DONE:
            piece = self.cur[1]
            self.journal.write("vessel", now, piece=piece, at="storage", slot=self.slots.get(piece, 1),
                               recovered_from=rt.name)
            self.stored.append(piece)
            self.run = None
            self.phase = "next"
            if self.queue and self._home(rt.name) is not None:
                # The next carrier needs this lane: back out and park first.
                self.seq = UndockSequence(rt, self.storage, self.journal, now)
                self.phase = "leave"

    def _leave(self, rt, now: float) -> None:
        """Backing out of storage."""
        if self._sequence_done(rt, now, "back out of storage"):
            self.phase = "away"

    def _away(self, rt, now: float) -> None:
        """A path to its park pose out of the way of storage."""
        try:
            path = timed_path_to_pose(self.view, self.rm, rt.pose(now), self._home(rt.name), self._blockers(rt, now))
        except NoPath as exc:
            self.error = f"recovery: no path for {rt.name} out of the way of storage: {exc}"
            self.done = True
            return
        self.follower = MoveFollower(path, rt.limiter, self.cfg)
        self.phase = "clear"

    def _clear(self, rt, now: float) -> None:
        """Driving out of the way of storage."""
        pose = rt.pose(now)
        if pose is None:
            return
        rt.drive(now, *self.follower.step(now, pose))
        if self.follower.done:
            rt.halt(now)
            self.phase = "next"

    # The phases of the current AGV after "next", in the order they usually come.
    PHASES = {"undock": _undock, "route": _route, "drive": _drive, "dock": _dock, "store": _store,
              "leave": _leave, "away": _away, "clear": _clear}
