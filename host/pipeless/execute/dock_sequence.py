"""Firmware docking and undocking of one AGV at one station: the one sequence that the
executor (every planned dock and undock, a resumed run's get-out moves among them) and the
battery exchange run.

Docking starts where a move handed the AGV over (the station's approach pose, or wherever
the strategy hands over). DOCK is sent once the firmware has the wheels-zero DRIVE: sent
earlier (a slow radio), it would be refused BUSY while the firmware still drives; after
STOP_WAIT_S it is sent anyway. A failed dock is journaled (DOCK_FAILED with its attempt)
and, up to `max_attempts`, backed out along the lane to the approach pose and approached
again with the follower's lane approach, each new approach measured as a hand-over
(`on_handover`). Success is journaled DOCKED and sets the runtime's `docked_at`.

Undocking reverses to the lane mouth (departure.py), or what is left of the lane for an
AGV that is not docked there (a resumed run found it part-way down). Stopped on the way
(the watchdog during a radio gap, a mode change), it finishes the reverse from where it
stands, up to `max_attempts` tries (UNDOCK_RETRY); success is journaled UNDOCKED.

Both are stepped once per control tick until `done`; `error` then says why one failed.
"""

from __future__ import annotations

import math
from typing import Callable

from ..control import FollowerConfig, MoveFollower, TimedPath
from ..model.create import MAX_DOCK_ATTEMPTS
from .departure import back_out_mm, lane_of, undock_distance

STOP_WAIT_S = 2.0          # DOCK goes out after this long even without the stop's ACK
BACK_OFF_MIN_MM = 20.0     # nearer the approach pose than this: approach again at once
BACK_OFF_EXTRA_MM = 60.0   # reverse this much past the approach pose before approaching again
BACK_OFF_SPEED_MM_S = 80.0
# Events with which the firmware ends an undocking it could finish from where it stands.
UNDOCK_RESUMABLE = ("WATCHDOG_STOP", "MODE_CHANGE", "STOPPED", None)


def dock_max_mm(station) -> float:
    """The firmware docking's distance limit from the approach pose: the lane and 200 mm."""
    return station.lane_mm + 200.0


class DockSequence:
    """DOCK at `station` (a model Station) from where `rt` (an AgvRuntime) stands now.

    follower_cfg() gives the pose controller's configuration for a new approach (called
    when one starts, so it can follow the link's current round-trip time); on_handover(now,
    attempt) is called when a new approach has ended, before its DOCK; max_mm is the DOCK
    distance limit (dock_max_mm by default)."""

    def __init__(self, rt, station, journal, now: float, *,
                 follower_cfg: Callable[[], FollowerConfig],
                 on_handover: Callable[[float, int], None] | None = None,
                 max_mm: float | None = None, max_attempts: int = MAX_DOCK_ATTEMPTS) -> None:
        self.rt, self.station, self.journal = rt, station, journal
        self.follower_cfg, self.on_handover = follower_cfg, on_handover
        self.max_mm = dock_max_mm(station) if max_mm is None else max_mm
        self.max_attempts = max_attempts
        self.attempts = 1
        self.phase = ""            # wait_stop | dock | backing | reapproach
        self.cmd = None
        self.follower: MoveFollower | None = None
        self.wait_since = 0.0
        self.done = False
        self.ok = False
        self.error = ""
        self._dock_when_stopped(now)

    def _dock_when_stopped(self, now: float) -> None:
        if self.rt.stop_delivered:
            self._send_dock()
        else:
            self.cmd = None
            self.phase = "wait_stop"
            self.wait_since = now

    def _send_dock(self) -> None:
        self.cmd = self.rt.command("DOCK", max_distance_mm=self.max_mm)
        self.phase = "dock"

    def on_mode_change(self, now: float) -> bool:
        """The Create dropped to Passive: a lane approach in progress backs off the tape
        (MoveFollower.on_mode_change). True when it reacted."""
        if self.phase == "reapproach" and self.follower is not None:
            self.follower.on_mode_change(now)
            return True
        return False

    def step(self, now: float) -> None:
        if self.done:
            return
        rt, st = self.rt, self.station
        if self.phase == "wait_stop":
            if rt.stop_delivered or now - self.wait_since > STOP_WAIT_S:
                self._send_dock()
            return
        if self.phase == "dock":
            self._on_dock_command(now)
            return
        if self.phase == "backing":
            if self.cmd is not None and self.cmd.finished:
                self.phase, self.follower = "reapproach", None
            return
        if self.phase == "reapproach":
            self._reapproach(now)

    def _on_dock_command(self, now: float) -> None:
        cmd, rt, st = self.cmd, self.rt, self.station
        if cmd is None or not cmd.finished:
            return
        if cmd.ok:
            rt.docked_at = st.name
            self.journal.write("event", now, agv=rt.name, code="DOCKED", station=st.name)
            self.done = self.ok = True
            return
        why = cmd.error or f"{cmd.event} (detail {cmd.detail})"
        self.journal.write("event", now, agv=rt.name, code="DOCK_FAILED", station=st.name,
                           attempt=self.attempts, why=why)
        if self.attempts >= self.max_attempts:
            self.done = True
            self.error = (f"docking at {st.name} failed {self.attempts} times (last: {why}); "
                          f"the AGV is stopped in front of the station")
            return
        # Back out along the lane to the approach pose, then approach again.
        pose = rt.pose(now)
        ap = st.approach
        back = 0.0 if pose is None else max(0.0, (pose[0] - ap.x) * math.cos(ap.theta)
                                             + (pose[1] - ap.y) * math.sin(ap.theta))
        if back > BACK_OFF_MIN_MM:
            self.cmd = rt.command("MOVE", distance_mm=-(back + BACK_OFF_EXTRA_MM), speed_mm_s=BACK_OFF_SPEED_MM_S)
            self.phase = "backing"
        else:
            self.phase, self.follower = "reapproach", None

    def _reapproach(self, now: float) -> None:
        rt = self.rt
        pose = rt.pose(now)
        if pose is None:
            return
        if self.follower is None:
            # Backed out along the lane: drive straight in again (the lane approach).
            self.follower = MoveFollower(TimedPath([(0.0, *pose)]), rt.limiter, self.follower_cfg(),
                                         lane=lane_of(self.station))
        rt.drive(now, *self.follower.step(now, pose))
        if self.follower.done:
            rt.halt(now)
            self.follower = None
            self.attempts += 1
            if self.on_handover is not None:
                self.on_handover(now, self.attempts)
            self._dock_when_stopped(now)


class UndockSequence:
    """Back `rt` out of `station`'s lane to its mouth. distance_mm: how far the first
    reverse goes (default: the whole lane when docked there, else what is left of it)."""

    def __init__(self, rt, station, journal, now: float, *, distance_mm: float | None = None,
                 max_attempts: int = MAX_DOCK_ATTEMPTS) -> None:
        self.rt, self.station, self.journal = rt, station, journal
        self.max_attempts = max_attempts
        self.attempts = 1
        self.done = False
        self.ok = False
        self.error = ""
        if distance_mm is None:
            docked = rt.docked_at == station.name
            distance_mm = undock_distance(station) if docked else back_out_mm(station, rt.pose(now))
        self.cmd = rt.back_out(distance_mm)

    def step(self, now: float) -> None:
        cmd, rt, st = self.cmd, self.rt, self.station
        if self.done or cmd is None or not cmd.finished:
            return
        if cmd.ok:
            rt.docked_at = None
            self.journal.write("event", now, agv=rt.name, code="UNDOCKED", station=st.name)
            self.done = self.ok = True
            return
        self.attempts += 1
        pose = rt.pose(now)
        if self.attempts <= self.max_attempts and pose is not None and cmd.event in UNDOCK_RESUMABLE:
            # Stopped on the way out (e.g. the watchdog during a radio gap): finish the
            # reverse from where it stands.
            left = back_out_mm(st, pose)
            self.journal.write("event", now, agv=rt.name, code="UNDOCK_RETRY",
                               why=str(cmd.error or cmd.event), remaining_mm=round(left))
            self.cmd = rt.back_out(left)
            return
        self.done = True
        self.error = f"undocking from {st.name} failed: {cmd.error or cmd.event}"
