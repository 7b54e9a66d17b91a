"""`--strategy classic`: the same plan executed the way the 2015 system did.

Every rule below is traced to the 2015 report (Garza et al., Advanced AGV Drive Control in a
Pipeless Plant, group project report, TU Dortmund, April 2015; "line N" = a line of its
plain-text edition); where the report is silent we pick the value most favourable to the
baseline and say so — a baseline must not be a straw man.

Time-based execution (lines 321, 364, 978–1001, 1016)
* A *plan clock* runs with plant time. Every action — undock, move, dock, station
  operation — starts at its scheduled time on that clock, never on an event: an operation
  waits for its slot even when the AGV docked early, an AGV leaves a station at its slot
  (line 1016: "all the events are time based and not event based"). An action whose
  predecessor overran starts as soon as that predecessor is done (the 2015 report says the plant
  "would no longer function correctly", line 364; we let it go on — favourable).
* The schedule's transit windows are the 2015 report's "groups" (line 321, same definition as the
  router's `Routes.groups`): the router's movement is shorter than its window — our plant's
  `planning.travel_slack` 1.5 is exactly the 2015 report's "each movement takes 15 seconds … the
  longest movement takes 10 seconds" (line 321) — and the unused rest of the window, where
  the router's profile stands still at the goal, is the "upper bound for correction time …
  added at the end of a group" (line 364). No margin is added on top of the plan's own.
* Plant-wide pause (lines 328, 344, 358, 999): the router's profile treats a rotation as a
  stop; when an AGV's profile reaches one, the plan clock and every AGV following a profile
  stop while the P controller turns that AGV (on camera feedback) to the profile's next
  heading (the 2015 report's `allOrientations`, line 328); then the clock continues where it
  stopped. The router planned a time for that rotation; the AGV stands through it after
  turning (the clock, not the AGV, decides when it goes on — lines 328, 344).
  A correction-phase rotation pauses the plant only while some other AGV is following its
  profile (the pause exists to keep profiles collision-free, line 344; favourable).

Moves (lines 356–362, 978–1001): per move leg
 1. initial correction with the P controller to the leg's start point if the AGV is more
    than 7 cm from it (lines 360, 997). A heading error alone is left to the profile's first
    rotation (favourable: no extra turn);
 2. feed-forward: the router's velocity profile sent open loop, one value per 100 ms
    (line 358), straight wheels (no feedback, line 356), with the pauses above;
 3. final correction (lines 360, 1001): rotate–translate–rotate with the 2015 report's P
    controller (control/classic.py: gains lines 556/566, thresholds 2° / 7 cm line 568) to
    the leg's end — for a station the lane mouth, 750 mm from the end stop (the 2015 report's
    "approximately 50 cm", line 360, is where our tapes already forbid turning; see
    ClassicExecutor.handover_pose) — and hands over to the firmware's line-following
    docking (lines 360–362). Each AGV corrects as soon as its own profile is over instead
    of waiting for the whole group (line 1001; favourable).
Favourable choices where the 2015 report is silent or worse: the schedule is the event strategy's
own, without the 2015 report's "large amount of wait time … introduced into the scheduler" (line
1016); the P gains are read in the one unit system that fits both numbers (control/
classic.py); docking, undocking and the station sequences are the same firmware and PLC
operations as in the event strategy. The router's dependency graph is kept as a safety net
only: an AGV whose profile would leave a waypoint another AGV has not cleared yet stops
there (the 2015 system had no such net). A move the router could not time at all runs alone as in
the event strategy while the plan clock stands (see _start).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..control import ClassicController
from ..control.classic import TRANSLATION_DONE_MM
from ..control.geometry import distance, wrap
from ..control.trajectory import TimedPath
from .actions import Action
from .executor import Agent, Executor
from ..planning.view import MOUTH_MM

FF_STEP_S = 0.1          # 2015 report line 358: profile values every 100 ms
MOVE_EPS_MM = 0.5        # a profile step moving less than this is a stop (or a turn in place)
TURN_EPS_RAD = 1e-3


@dataclass(frozen=True)
class ProfilePiece:
    """A stretch of a router profile: T translate, R rotate in place, W wait."""

    kind: str
    t0: float
    t1: float
    heading: float   # planned heading at the end of the piece


def profile_pieces(path: TimedPath) -> list[ProfilePiece]:
    """The profile cut into translate / rotate / wait pieces (consecutive steps merged)."""
    out: list[ProfilePiece] = []
    for i in range(len(path.t) - 1):
        a, b = path.poses[i], path.poses[i + 1]
        if math.hypot(b[0] - a[0], b[1] - a[1]) > MOVE_EPS_MM:
            kind = "T"
        elif abs(wrap(b[2] - a[2])) > TURN_EPS_RAD:
            kind = "R"
        else:
            kind = "W"
        if out and out[-1].kind == kind:
            out[-1] = ProfilePiece(kind, out[-1].t0, path.t[i + 1], b[2])
        else:
            out.append(ProfilePiece(kind, path.t[i], path.t[i + 1], b[2]))
    return out


def motion_end(pieces: list[ProfilePiece]) -> float:
    """Profile time after which the AGV only stands: the correction time begins there."""
    moving = [p for p in pieces if p.kind != "W"]
    return moving[-1].t1 if moving else 0.0


class ClassicMove:
    """One move leg the 2015 way: correct_start → track (feed-forward) → correct_end → done.

    `state` is "track" while the profile is being fed (what the battery exchange checks)."""

    def __init__(self, action: Action) -> None:
        self.action = action
        self.pieces = profile_pieces(action.path)
        self.t_motion_end = motion_end(self.pieces)
        self.state = "track"
        self.tau = 0.0                    # profile time (advances with the plan clock)
        self.ctrl: ClassicController | None = None
        self.corner = False               # ctrl is a feed-forward rotation (pauses the plant)
        self.turned: set[int] = set()     # rotation pieces already done
        self.dep_hold = False             # stopped by the dependency graph (profile waits)
        self.last: float | None = None

    @property
    def rotating(self) -> bool:
        return self.ctrl is not None and self.ctrl.rotating and not self.ctrl.done

    @property
    def feeding(self) -> bool:
        """Following its profile (open loop) — what a rotation pause must stop."""
        return self.state == "track" and not self.corner

    @property
    def done(self) -> bool:
        return self.state == "done"

    def piece_at(self, tau: float) -> tuple[int, ProfilePiece | None]:
        for i, p in enumerate(self.pieces):
            if p.t0 - 1e-9 <= tau < p.t1:
                return i, p
        return len(self.pieces), None


class ClassicExecutor(Executor):
    """The time-based strategy, through the executor's strategy hooks (Executor docstring)."""

    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        self.plan_clock = 0.0
        self._last_step: float | None = None
        self.rotation_pause_s = 0.0       # plant time spent in plant-wide rotation pauses
        self.rotation_pauses = 0
        self._was_paused = False
        self._pause_began = 0.0
        self._pause_agvs: list[str] = []

    # ------------------------------------------------------------ plan clock
    def _moves(self):
        for a in self.agents.values():
            cur = a.current
            if cur is not None and cur.kind == "move" and cur.state == "running" \
                    and isinstance(a.follower, ClassicMove):
                yield a, a.follower

    def clock_paused(self) -> bool:
        """Plant-wide pause: a profile rotation, or a correction rotation while another AGV
        follows its profile (lines 328, 344), a battery exchange (2015 report, ch. 6, line 912:
        "pause the operation of the plant"), or a move that runs alone."""
        if self.paused_by is not None or self.operator_hold:
            return True
        for a in self.agents.values():
            cur = a.current
            if cur is not None and cur.exclusive and cur.state == "running" and cur.kind == "move" \
                    and a.phys.name not in self.lost:
                return True   # a move the router could not time runs alone (see _start)
        moves = list(self._moves())
        for agent, m in moves:
            if not m.rotating:
                continue
            if m.corner:
                return True
            if any(o is not agent and om.feeding for o, om in moves):
                return True
        return False

    def step(self, now: float) -> None:
        if self._last_step is not None and not self.done:
            was = self._was_paused
            self.advance_clock(now - self._last_step)
            if self._was_paused and not was:
                self._pause_began = now
                self._pause_agvs = sorted(a.phys.name for a, m in self._moves() if m.rotating)
            elif was and not self._was_paused:
                # Journal every plant-wide pause, so a run's lost time can be accounted for.
                self.journal.write("event", now, code="PLANT_PAUSE", strategy="classic",
                                   rotating=self._pause_agvs, s=round(now - self._pause_began, 2),
                                   plan_clock=round(self.plan_clock, 2))
        self._last_step = now
        super().step(now)

    def advance_clock(self, dt: float) -> None:
        """Plant time dt has passed: run the plan clock and the profiles unless paused."""
        paused = self.clock_paused()
        if paused:
            if any(m.rotating for _, m in self._moves()):
                self.rotation_pause_s += dt
                if not self._was_paused:
                    self.rotation_pauses += 1
        else:
            self.plan_clock += dt
            for agent, m in self._moves():
                if m.state == "track" and not m.dep_hold:
                    m.tau += dt
        self._was_paused = paused

    # ------------------------------------------------------------ conditions
    def reached(self, role: str, leg_index: int, k: int) -> bool:
        agent = self.agents.get(role)
        a = agent.by_leg.get(leg_index) if agent else None
        if a is None or a.state != "running" or a.kind != "move" or not isinstance(agent.follower, ClassicMove):
            return super().reached(role, leg_index, k)
        m = agent.follower
        if m.state in ("correct_end", "done"):
            return True
        k = min(k, len(a.waypoint_t) - 1)
        if m.state == "correct_start":
            return a.waypoint_t[k] <= 0.0
        return m.tau >= a.waypoint_t[k] - 1e-6

    def why_waiting(self, agent: Agent, a: Action, now: float) -> str:
        why = super().why_waiting(agent, a, now)
        if why:
            return why
        if self.plan_clock < a.planned_start - 1e-6:
            return f"its time slot at plan time {a.planned_start:.1f} s (plan clock {self.plan_clock:.1f} s)"
        return ""

    # --------------------------------------------------------------- moves
    def start_action(self, agent: Agent, a: Action, now: float) -> None:
        if a.kind != "move" or a.exclusive:
            # A move the router found no collision-free timing for has no profile to feed
            # forward (the 2015 router always produced one): it runs alone as in the event
            # strategy, on a free path around the standing AGVs, while the plan clock and
            # every profile stand still (clock_paused).
            return super().start_action(agent, a, now)
        a.state, a.started_at = "running", now
        phys = agent.phys
        m = ClassicMove(a)
        pose = phys.pose(now)
        start = a.path.start
        if pose is not None and distance(pose, start) > TRANSLATION_DONE_MM:
            m.state = "correct_start"
            m.ctrl = self._controller(agent, [(start[0], start[1])], start[2])
        agent.follower = m
        self.journal.write("task_start", now, task=f"{agent.role}.leg{a.leg_index}", kind="move",
                           agv=phys.name, role=agent.role, station=a.station, strategy="classic")

    def _controller(self, agent: Agent, points, heading) -> ClassicController:
        lim = self.plant.limits
        return ClassicController(points, heading, agent.phys.limiter, lim.speed_mm_s, lim.turn_rate_rad_s)

    def _final_correction(self, agent: Agent, a: Action) -> ClassicController:
        # To the leg's end: for a station that is the lane mouth, facing into the lane.
        end = a.path.end
        return self._controller(agent, [(end[0], end[1])], end[2])

    def handover_pose(self, st):
        """Where the classic hands over to firmware docking: the lane mouth, MOUTH_MM outside
        the approach pose, i.e. 450 + 300 = 750 mm from the end stop. The 2015 system corrected the
        pose ~50 cm from the station (line 360), but on this plant the dock tapes begin 100 mm
        outside the approach pose, and the P controller's final in-place rotation there
        sweeps the Create's cliff sensors over them (Safe mode: Passive, the AGV is stuck;
        seen in the simulator). The mouth is the nearest point where the 2015 report's correction
        can rotate; the firmware's line following covers the extra 30 cm."""
        m = st.approach.offset(-MOUTH_MM)
        return (m.x, m.y, m.theta)

    def dock_max_mm(self, st) -> float:
        return st.lane_mm + MOUTH_MM + 200.0

    def run_move(self, agent: Agent, a: Action, now: float) -> None:
        if a.exclusive or not isinstance(agent.follower, ClassicMove):
            return super().run_move(agent, a, now)   # a move alone (see _start)
        phys = agent.phys
        m: ClassicMove = agent.follower
        dt = 0.0 if m.last is None else max(0.0, now - m.last)
        m.last = now
        pose = phys.pose(now)
        if pose is None or phys.est.stale(now):
            phys.halt(now)
            agent.waiting_for = "pose estimate"
            return
        if m.state in ("correct_start", "correct_end"):
            left, right = m.ctrl.step(now, pose)
            if self.protective_stop(agent, now, pose, left, right):
                return
            phys.drive(now, left, right)
            if m.ctrl.done:
                phys.halt(now)
                if not phys.wheels_idle:
                    return  # the stop must reach the firmware before DOCK (else it is BUSY)
                m.ctrl = None
                if m.state == "correct_start":
                    m.state = "track"
                else:
                    m.state = "done"
                    self.finish_action(agent, a, now)
            return
        # state "track": feed-forward
        if m.corner:
            left, right = m.ctrl.step(now, pose)
            phys.drive(now, left, right)
            if m.ctrl.done:
                m.ctrl, m.corner = None, False
            return
        if self.clock_paused():
            # Everyone following a profile stops while the plant is paused (lines 328, 344).
            agent.held = True
            phys.drive(now, *phys.limiter.command(0.0, 0.0, dt))
            return
        # Safety net: do not leave a waypoint another AGV has not cleared (router graph).
        unmet = self.unmet(a)
        hold = False
        if unmet:
            n = len(a.waypoint_t) - 1
            j = min(min(d.waypoint for d in unmet), n)
            if m.tau >= a.waypoint_t[j] - 1e-6:
                hold = True
                d = next(d for d in unmet if min(d.waypoint, n) == j)
                agent.waiting_for = f"{d.agv} to get past it on its way"
        agent.held = m.dep_hold = hold
        if hold:
            phys.drive(now, *phys.limiter.command(0.0, 0.0, dt))
            return
        if m.tau >= m.t_motion_end:
            m.state = "correct_end"
            m.ctrl = self._final_correction(agent, a)
            phys.drive(now, *m.ctrl.step(now, pose))
            return
        i, piece = m.piece_at(m.tau)
        if piece is not None and piece.kind == "R" and i not in m.turned:
            m.turned.add(i)
            m.ctrl, m.corner = self._controller(agent, [], piece.heading), True
            phys.drive(now, *m.ctrl.step(now, pose))
            return
        v = 0.0
        if piece is not None and piece.kind == "T":
            v = a.path.sample(math.floor(m.tau / FF_STEP_S) * FF_STEP_S).v
        left, right = phys.limiter.command(v, 0.0, dt)
        if self.protective_stop(agent, now, pose, left, right):
            return   # the profile's clock runs on; the final correction takes it to the goal
        phys.drive(now, left, right)


__all__ = ["ClassicExecutor", "ClassicMove", "ProfilePiece", "motion_end", "profile_pieces",
           "FF_STEP_S"]
