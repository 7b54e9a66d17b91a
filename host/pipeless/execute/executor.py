"""The event-driven executor: runs a Plan on a plant, following the action dependency graph.

Step-driven: `step(now)` is called every tick by the run loop (after the AGV clients have
been stepped, before the simulator advances). It

* feeds each AGV's telemetry and the camera's fixes into the pose estimators;
* for each AGV (a *role* of the plan, driven by a physical AGV that can change at a
  battery exchange) advances its current action:
    move    MoveFollower along the planned trajectory; holds before a waypoint whose
            dependencies are not met yet; ends on the approach pose within tolerance;
    dock    firmware DOCK (dock_sequence.py); a failed dock is backed out and retried from
            the approach pose (bounded), then the run stops with a clear message;
    undock  firmware UNDOCK back to the lane mouth (dock_sequence.py);
    op      the station operation (StationRun on the station driver) starts when DOCKED
            has arrived and ends when the PLC reports the last step done;
* runs battery exchanges (Garza et al., Advanced AGV Drive Control in a Pipeless Plant, group
  project report, TU Dortmund, April 2015, ch. 6) when telemetry shows an AGV below the threshold at
  storage with no vessel aboard: plant-wide pause, the low AGV goes to a free charger and
  the charged spare takes over its role;
* notices dead links: the firmware watchdog stops that AGV; the others keep going until
  their dependencies on it hold them, and the run ends "stopped" with a resumable journal;
* runs a move *alone* when the router found no collision-free timing for it, or when AGVs
  wait for each other in a ring (a cycle in the dependency graph) for CYCLE_S: the others
  finish what they do and stand still, the move takes a fresh path around them on the
  planner's roadmap, and nobody starts a new motion until it has arrived;
* gives each piece a storage slot at its first pick-up, within the plant's capacity
  (storage.py); a station that fails or never finishes ends the run with a message naming
  station, operation, step and device and saying where the vessel is (journaled too);
* writes the journal and collects the figures of the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

from ..control import FollowerConfig, MoveFollower, TimedPath
from ..model.create import MAX_DOCK_ATTEMPTS
from ..model.pose import Pose
from ..model.plant import Plant
from ..planning.roadmap import NoPath, Roadmap, pre_approach
from ..planning.view import MOUTH_MM, planning_plant
from ..stations import StationDriver, StationRun, build_steps
from ..stations.base import OpStatus
from .actions import Action, completes_layer
from .activity import ActivityLog
from .agv_runtime import AgvRuntime
from .departure import lane_of
from .dock_sequence import DockSequence, UndockSequence, dock_max_mm
from .exchange import Exchange, pick_exchange, timed_path_to, timed_path_to_pose
from .handover import Handover, measure_handover
from .journal import Journal
from .metrics import RunMetrics
from .protective_stop import blocking_agv
from .resources import TruthSource
from .run_control import RunControl
from .storage import StorageSlots
from .vda_agv import Waypoint, leg_nodes

CONTROL_PERIOD_S = 0.05
POSE_SAMPLE_S = 0.5
DEADLOCK_S = 240.0         # no action started or ended for this long, all waiting: deadlock
CYCLE_S = 10.0             # a wait-for cycle standing this long is broken by a move alone
MAX_CYCLE_BREAKS = 8       # more breaks than this in one run: the plan is hopeless, stop
STALL_END_S = 8.0          # nothing can move for this long after a failure: end the run


@dataclass
class Agent:
    """One role of the plan and the physical AGV currently playing it."""

    role: str
    phys: AgvRuntime
    actions: list[Action]
    idx: int = 0
    follower: MoveFollower | None = None
    cmd: Any = None                   # firmware command in progress
    station_run: StationRun | None = None
    dock: DockSequence | UndockSequence | None = None   # a dock or undock in progress
    waiting_for: str = ""             # why the next action has not started (display)
    held: bool = False                # a move is held at a dependency
    blocked_by: str | None = None     # role whose progress the current action waits for
    protective_by: str | None = None  # the AGV its protective stop holds it for
    vessel: str | None = None         # piece whose vessel is aboard

    def __post_init__(self) -> None:
        self.by_leg = {a.leg_index: a for a in self.actions if a.leg_index is not None}

    @property
    def current(self) -> Action | None:
        return self.actions[self.idx] if self.idx < len(self.actions) else None

    @property
    def finished(self) -> bool:
        return self.idx >= len(self.actions)

    def status(self) -> str:
        a = self.current
        if a is None:
            return "standing by" if not self.actions else "all its work done"
        if a.state == "running":
            extra = " (paused to let another AGV pass)" if self.held else ""
            return f"{a.label}{extra}"
        return f"waiting: {self.waiting_for or a.label}"


@dataclass
class ExecConfig:
    follower: FollowerConfig = field(default_factory=FollowerConfig)
    # Park poses are not hand-overs: a looser final tolerance saves time there.
    park_follower: FollowerConfig = field(default_factory=lambda: FollowerConfig(
        pos_tol_mm=40.0, heading_tol_rad=math.radians(5.0), settle_s=0.0))
    control_period_s: float = CONTROL_PERIOD_S
    pose_sample_s: float = POSE_SAMPLE_S
    max_dock_attempts: int = MAX_DOCK_ATTEMPTS
    battery_exchange: bool = True
    exchange_below_pct: float = 30.0
    reached_tol_mm: float = 25.0


class Executor:
    """Event-driven execution: an action starts when its dependencies are met, then runs.

    Strategy interface. A strategy (the classic, time-based one in classic.py) subclasses
    the executor and overrides only these public hooks; everything else is internal:
        step(now)                           one control tick
        reached(role, leg, k)               has that role passed waypoint k of its leg
        why_waiting(agent, action, now)     "" when the action may start, else the reason
        start_action(agent, action, now)    begin an action whose wait is over
        run_move(agent, action, now)        drive a running move one tick
        handover_pose(station)              where a move hands over to firmware docking
        dock_max_mm(station)                the firmware docking's distance limit
    and may call finish_action(agent, action, now), unmet(action), fail(now, message) and
    protective_stop(agent, now, pose, left, right) before it commands wheels.
    """

    def __init__(self, plant: Plant, actions: dict[str, list[Action]], agvs: dict[str, AgvRuntime],
                 roles: dict[str, str], stations: StationDriver, journal: Journal,
                 cfg: ExecConfig | None = None, truth: TruthSource | None = None,
                 vessels: dict[str, dict] | None = None, slots: dict[str, int] | None = None,
                 layers_done: set | None = None, recipe_layers: dict | None = None,
                 spares: list[str] | None = None, positions: dict | None = None,
                 on_progress: Callable[[dict], None] | None = None,
                 control: RunControl | None = None) -> None:
        self.plant = plant
        self.control = control                # operator pause (read once per step)
        self.operator_hold = False
        self.cfg = cfg or ExecConfig(exchange_below_pct=plant.exchange_below_pct)
        self.agvs = agvs                      # physical name -> runtime
        self.agents = {role: Agent(role, agvs[phys], actions[role]) for role, phys in roles.items()}
        self.stations = stations
        self.journal = journal
        self.activity = ActivityLog(journal)  # what each AGV does, for the time budget
        self.truth = truth
        self.positions = positions
        self.spares = list(spares or [])
        self.vessels = dict(vessels or {})    # piece -> {"at": "storage"|"agv:NAME", "slot": n}
        self.slots = dict(slots or {})        # piece -> storage slot
        self.layers_done: set[tuple[str, int]] = set(layers_done or set())
        self.recipe_layers = recipe_layers or {}  # (piece, layer) -> {colour: ml}
        self.store_done_at: dict[tuple[str, int], float] = {}
        self.on_progress = on_progress
        self.skip_steps: dict = {}            # (piece, layer) -> {(op, station)} done before a resume
        self.handovers: list[Handover] = []
        self.status = "running"               # running | completed | stopped | failed
        self.message = ""
        self.started_at: float | None = None
        self.ended_at: float | None = None
        self.paused_by: str | None = None     # battery exchange in progress (role)
        self.exchange: "Exchange | None" = None
        self.exchanges: list[dict] = []
        self.lost: dict[str, float] = {}      # physical AGV -> when its link was found dead
        self.stall_since: float | None = None
        self._alone_ready: set[str] = set()  # roles whose move alone waits only for stillness
        self._cycle: tuple = ()
        self._cycle_since: float | None = None
        self.cycle_breaks: list[dict] = []
        self._roadmap = None
        self._progress_mark: tuple = ()
        self._progress_t = 0.0
        self._next_ctrl = 0.0
        self._next_progress = 0.0
        self.task_log: list[dict] = []        # actual task start/end for the Gantt
        # Separation, collisions, link-death stops and pose samples: measured, never acted on.
        self.metrics = RunMetrics(plant, agvs, truth, journal, self.cfg.pose_sample_s)
        for agent in self.agents.values():
            agent.vessel = next((p for p, v in self.vessels.items() if v.get("at") == f"agv:{agent.phys.name}"), None)
        self.storage_slots = self._storage_slots()

    def _storage_slots(self) -> StorageSlots:
        """Slots held at the start: pieces already under way (a resumed run) keep theirs."""
        stores = self.plant.of_type("storage")
        cap = stores[0].capacity if stores and stores[0].capacity else max(1, len(self.recipe_layers_by_piece()))
        layers = {p: len(ls) for p, ls in self.recipe_layers_by_piece().items()}
        ss = StorageSlots(cap, self.plant.hardening_s, layers)
        for piece, n in layers.items():
            done = sum(1 for x in range(n) if (piece, x) in self.layers_done)
            at = str(self.vessels.get(piece, {}).get("at", ""))
            if done == n or not (done or at.startswith("agv:")):
                continue  # finished (taken out), or not started yet (no slot until its first pick-up)
            slot = self.vessels.get(piece, {}).get("slot") or self.slots.get(piece)
            if slot is not None and 1 <= int(slot) <= ss.capacity and int(slot) not in ss.slot_of.values():
                ss.slot_of[piece] = int(slot)
        return ss

    # ------------------------------------------------------------------ public
    @property
    def done(self) -> bool:
        return self.status != "running"

    def step(self, now: float) -> None:
        if self.done:
            return
        if self.started_at is None:
            self.started_at = now
        self._follow_operator(now)
        for phys in self.agvs.values():
            for ev in phys.ingest(now):
                self.journal.write("event", now, agv=phys.name, code=ev.name, detail=ev.detail,
                                   ref_seq=ev.ref_seq)
                if ev.name == "MODE_CHANGE":
                    self._on_mode_change(phys, now)
                elif ev.name == "BUMP":
                    self._on_contact(phys, now)
            phys.service(now)
        self._check_links(now)
        if now + 1e-9 >= self._next_ctrl:
            self._next_ctrl = now + self.cfg.control_period_s
            if self.exchange is not None:
                self.exchange.step(now)
            for agent in self.agents.values():
                if agent.phys.name in self.lost:
                    continue
                if self.exchange is not None and self.exchange.agent is agent:
                    continue  # its AGV is being exchanged; the role waits for the spare
                self._advance(agent, now)
            self.activity.note(self, now)
            self._check_end(now)
        self.metrics.sample(now)
        if self.on_progress and now >= self._next_progress:
            self._next_progress = now + 1.0
            self.on_progress(self.progress(now))

    def _follow_operator(self, now: float) -> None:
        hold = self.control is not None and self.control.paused
        if hold != self.operator_hold:
            self.operator_hold = hold
            self.journal.write("event", now, code="OPERATOR_PAUSE" if hold else "OPERATOR_RESUME")

    def _on_contact(self, phys: AgvRuntime, now: float) -> None:
        """The firmware ended a motion on its bumper outside a dock lane (docking ends on the
        bumper as DOCKED, never as BUMP): the AGV touched something no plan knows of, a
        person or an object, or another AGV. Driving on would push it; every AGV stops and
        the run ends until someone has looked (a resume plans from where they stand)."""
        pose = phys.pose(now)
        where = f" at ({pose[0]:.0f}, {pose[1]:.0f})" if pose is not None else ""
        role = next((a.role for a in self.agents.values() if a.phys is phys), phys.name)
        self.journal.write("event", now, agv=phys.name, code="UNEXPECTED_CONTACT", role=role)
        self.fail(now, f"{phys.name} ({role}) touched something{where} (its bumper, outside a dock "
                       f"lane): every AGV was stopped. {self._resume_hint()}")

    def _on_mode_change(self, phys: AgvRuntime, now: float) -> None:
        """The Create dropped out of Safe mode (the firmware takes it back at once): a
        follower in a lane backs straight off the tape instead of pushing on (see
        MoveFollower.on_mode_change)."""
        for agent in self.agents.values():
            if agent.phys is not phys:
                continue
            react = getattr(agent.follower, "on_mode_change", None)
            if react is not None:
                react(now)
                phys.halt(now)
            elif isinstance(agent.dock, DockSequence) and agent.dock.on_mode_change(now):
                phys.halt(now)

    def on_camera(self, agv: str, t_capture: float, pose: Pose) -> None:
        rt = self.agvs.get(agv)
        if rt is not None:
            rt.est.on_camera(t_capture, pose)

    def progress(self, now: float) -> dict:
        total = sum(len(v) for v in self.recipe_layers_by_piece().values())
        pieces_total = len(self.recipe_layers_by_piece())
        pieces_done = sum(1 for p, ls in self.recipe_layers_by_piece().items()
                          if all((p, layer) in self.layers_done for layer in ls))
        return {"t": now, "layers_done": len(self.layers_done), "layers_total": total,
                "pieces_done": pieces_done, "pieces_total": pieces_total,
                "agvs": {role: {"agv": a.phys.name, "status": a.status(),
                                "battery": a.phys.battery_pct, "vessel": a.vessel}
                         for role, a in self.agents.items()},
                "status": self.status, "paused": self.paused_by}

    def recipe_layers_by_piece(self) -> dict[str, list[int]]:
        out: dict[str, list[int]] = {}
        for (p, layer) in self.recipe_layers:
            out.setdefault(p, []).append(layer)
        return out

    def stop(self, now: float, status: str, message: str) -> None:
        """End the run: stop every AGV, journal the end."""
        if self.done:
            return
        self.status, self.message, self.ended_at = status, message, now
        for phys in self.agvs.values():
            if phys.name not in self.lost and phys.client.connected:
                try:
                    phys.command("STOP")
                except Exception:  # noqa: BLE001 - stopping is best effort
                    pass
        self.journal.write("end", now, status=status, message=message)
        self.journal.sync()

    # ------------------------------------------------------------- conditions
    def reached(self, role: str, leg_index: int, k: int) -> bool:
        """Has role's AGV reached waypoint k of its leg `leg_index`?"""
        agent = self.agents.get(role)
        if agent is None:
            return True  # an AGV not in this run cannot hold anyone
        a = agent.by_leg.get(leg_index)
        if a is None:
            return True
        if a.state == "done":
            return True
        if a.state != "running":
            return False
        if a.exclusive and a.kind in ("move", "dock", "undock"):
            # Runs alone on a path of its own (not the planned one): only its start and its
            # end mean anything to the others, who stand still meanwhile.
            return k == 0
        if a.kind == "move" and getattr(agent.phys, "node_level", False):
            node_of = getattr(a, "_node_of", None)
            return node_of is not None and agent.phys.node_reached >= node_of[min(k, len(node_of) - 1)]
        if a.kind == "move":
            f = agent.follower
            if f is None:
                return False
            if f.state != "track":
                return True
            k = min(k, len(a.waypoint_s) - 1)
            return (f.tau >= a.waypoint_t[k] - 1e-6
                    and f.s_robot >= a.waypoint_s[k] - self.cfg.reached_tol_mm)
        return k == 0  # dock/undock: started; later waypoints only once it is done

    def unmet(self, action: Action) -> list:
        return [d for d in action.deps if not self.reached(d.agv, d.leg, d.reached)]

    def _after_blocker(self, action: Action) -> tuple[str, str] | None:
        for role, idx in action.after:
            other = self.agents.get(role)
            if other is not None and other.actions[idx].state != "done":
                return role, f"{role}: {other.actions[idx].label}"
        return None

    def _alone_running(self, agent: Agent) -> Agent | None:
        """Another AGV whose current motion runs alone (the others stand still for it; also
        when its link died on the way: it stands where no plan put it)."""
        for o in self.agents.values():
            if o is agent:
                continue
            cur = o.current
            if cur is not None and cur.state == "running" and cur.exclusive \
                    and cur.kind in ("move", "dock", "undock") and getattr(cur, "_goal_wait", None) is None:
                return o
        return None

    def _goal_occupant(self, agent: Agent, a: Action, now: float) -> str | None:
        """Another AGV standing within the plan's separation of where a move alone ends (the
        approach pose and the straight in to it, or the park pose): the roadmap's path
        around standing AGVs cannot avoid its own goal."""
        if a.station in self.plant.stations:
            st = self.plant.stations[a.station]
            ends = [pre_approach(st), (st.approach.x, st.approach.y)]
        else:
            ends = [(a.path.end[0], a.path.end[1])]
        need = self.plant.limits.footprint_mm + self.plant.limits.safety_margin_mm
        for rt in self.agvs.values():
            if rt is agent.phys or (p := rt.pose(now)) is None:
                continue
            if any(math.hypot(p[0] - x, p[1] - y) < need for x, y in ends):
                return rt.name
        return None

    def _station_free_for(self, agent: Agent, a: Action) -> tuple[str, str] | None:
        """A move alone ignores the plan's timing, so it must not drive to the mouth of a
        lane that another AGV will still back out of: wait for the station order first."""
        nxt = agent.actions[a.index + 1] if a.index + 1 < len(agent.actions) else None
        if nxt is not None and nxt.kind == "dock" and nxt.station == a.station:
            return self._after_blocker(nxt)
        return None

    def _moving_others(self, agent: Agent) -> list:
        return [o for o in self.agents.values() if o is not agent and o.current is not None
                and o.current.state == "running" and o.current.kind in ("move", "dock", "undock")
                and not (o.held and max(abs(o.phys.limiter.left), abs(o.phys.limiter.right)) < 5.0)]

    def why_waiting(self, agent: Agent, a: Action, now: float) -> str:
        """'' if the action may start now, else why not (and `agent.blocked_by` = the role
        it waits for, when it waits for another AGV)."""
        agent.blocked_by = None
        self._alone_ready.discard(agent.role)
        if self.operator_hold:
            return "the operator's pause"
        if self.paused_by is not None and self.paused_by != agent.role and a.kind != "op":
            return f"plant paused for the battery exchange of {self.paused_by}"
        motion = a.kind != "op"
        if motion:
            alone = self._alone_running(agent)
            if alone is not None:
                return f"{alone.role}'s move alone to finish"
        if not a.exclusive:
            why = self._start_gate(agent, a)
            if why:
                return why
        b = self._after_blocker(a) or (self._station_free_for(agent, a) if a.exclusive else None)
        if b:
            agent.blocked_by = b[0]
            return b[1]
        if a.kind == "op" and a.op == "pickup" and a.layer:
            t_store = self.store_done_at.get((a.piece, a.layer - 1))
            if t_store is None and (a.piece, a.layer - 1) not in self.layers_done:
                return f"layer {a.layer} of {a.piece} back in storage"  # the previous one, counted from 1
            if t_store is not None and now < t_store + self.plant.hardening_s:
                return f"hardening of {a.piece} until t={t_store + self.plant.hardening_s:.0f} s"
        if a.kind == "op" and a.op == "pickup" and a.piece not in self.storage_slots.slot_of:
            # The piece's first pick-up: its vessel needs a storage slot (plant capacity).
            slot, why = self.storage_slots.admit(a.piece, now, prefer=self.slots.get(a.piece))
            if why:
                return why
            self.slots[a.piece] = slot
            self.vessels[a.piece] = {"at": "storage", "slot": slot}
            self.journal.write("vessel", now, piece=a.piece, at="storage", slot=slot, admitted=True)
        if motion:
            if a.exclusive:
                # A transit the router could not time safely (or one that breaks a wait-for
                # cycle) runs alone: the others finish what they are doing and stand still.
                if self._moving_others(agent):
                    self._alone_ready.add(agent.role)
                    return "the plant to stand still (this move runs alone: the plan has no safe timing for it)"
            else:
                # Reserve the plant for a move alone that waits only for stillness, so that
                # new moves of the others cannot starve it.
                ready = sorted(r for r in self._alone_ready if r != agent.role)
                if ready:
                    return f"the plant to stand still for {ready[0]}'s move alone"
        return ""

    # ---------------------------------------------------------------- actions
    def _advance(self, agent: Agent, now: float) -> None:
        if getattr(agent.phys, "node_level", False) and not self._vehicle_ready(agent, now):
            return
        for _ in range(4):  # several instant actions may complete in one control step
            a = agent.current
            if a is None:
                return
            if a.state == "pending":
                why = self.why_waiting(agent, a, now)
                agent.waiting_for = why
                if why:
                    if agent.phys.client.connected and not agent.phys.wheels_idle:
                        agent.phys.halt(now)
                    return
                self.start_action(agent, a, now)
            if a.state == "running":
                self._run(agent, a, now)
            if a.state in ("done", "skipped"):
                agent.idx += 1
                agent.follower = None
                agent.cmd = None
                agent.dock = None
                agent.station_run = None
                agent.held = False
                continue
            return

    def start_action(self, agent: Agent, a: Action, now: float) -> None:
        a.state, a.started_at = "running", now
        agent.blocked_by = None
        phys = agent.phys
        if getattr(phys, "node_level", False):
            self._start_vehicle_action(agent, a, now)
            return
        if a.kind == "move":
            agent.follower = self._follower(a.path, a.station, phys)
            self.journal.write("task_start", now, task=f"{agent.role}.leg{a.leg_index}", kind="move",
                               agv=phys.name, role=agent.role, station=a.station)
        elif a.kind == "dock":
            st = self.plant.stations[a.station]
            self._handover(agent, a, now, 1)
            agent.dock = DockSequence(
                phys, st, self.journal, now, max_mm=self.dock_max_mm(st), max_attempts=self.cfg.max_dock_attempts,
                follower_cfg=lambda: self.follower_for_link(self.cfg.follower, agent.phys),
                on_handover=lambda t, attempt: self._handover(agent, a, t, attempt))
        elif a.kind == "undock":
            # Back out to the lane mouth, where the plan's next move starts (dock_sequence.py).
            agent.dock = UndockSequence(phys, self.plant.stations[a.station], self.journal, now,
                                        max_attempts=self.cfg.max_dock_attempts)
        elif a.kind == "op":
            self._start_op(agent, a, now)

    def _follower(self, path: TimedPath, station: str | None, phys: AgvRuntime) -> MoveFollower:
        """A move to a station ends with the lane approach (mouth → approach pose, see
        MoveFollower); a move to a park place with a looser final pose."""
        st = self.plant.stations.get(station) if station else None
        cfg = self.cfg.follower if st is not None else self.cfg.park_follower
        return MoveFollower(path, phys.limiter, self.follower_for_link(cfg, phys),
                            lane=lane_of(st) if st is not None else None)

    def _start_gate(self, agent: Agent, a: Action) -> str:
        """The first unmet dependency on starting action `a` (its waypoint 0), as the reason
        to wait ('' if none); records which AGV it waits for."""
        unmet = [d for d in self.unmet(a) if d.waypoint == 0]
        if not unmet:
            return ""
        d = unmet[0]
        agent.blocked_by = d.agv
        return f"{d.agv} to get past it on its way"

    def _entry_blocker(self, agent: Agent, a: Action) -> str:
        """Why the AGV may not drive from the mouth into the lane yet ('' if it may): the
        lane belongs to the next dock leg, so that leg's start conditions must hold (a
        skipped planned wait would otherwise bring it in early)."""
        nxt = agent.actions[a.index + 1] if a.index + 1 < len(agent.actions) else None
        if nxt is None or nxt.kind != "dock" or nxt.station != a.station:
            return ""
        if not nxt.exclusive:
            why = self._start_gate(agent, nxt)
            if why:
                return f"{why} (lane of {a.station})"
        b = self._after_blocker(nxt)
        if b:
            agent.blocked_by = b[0]
            return b[1]
        return ""

    def follower_for_link(self, cfg: FollowerConfig, phys: AgvRuntime) -> FollowerConfig:
        """A slow radio (commands arriving 0.1 s and more late) makes the same gains
        overshoot: soften them and slow the final approach in proportion."""
        rtt = phys.client.stats.rtt_mean if phys.client.stats.rtt_samples else 0.0
        if not rtt or rtt < 0.12:
            return cfg
        from dataclasses import replace as _r
        k = min(1.0, 0.12 / rtt)
        return _r(cfg, k_theta=cfg.k_theta * k, k_x=cfg.k_x * k, align_gain=cfg.align_gain * k,
                  final_speed_mm_s=max(25.0, cfg.final_speed_mm_s * k), final_turn_rad_s=cfg.final_turn_rad_s * k,
                  settle_s=cfg.settle_s + 2 * rtt, final_timeout_s=cfg.final_timeout_s * 2,
                  lane_speed_mm_s=max(60.0, cfg.lane_speed_mm_s * k), lane_slow_mm_s=max(30.0, cfg.lane_slow_mm_s * k),
                  lane_max_turn_rad_s=cfg.lane_max_turn_rad_s * k)

    def dock_max_mm(self, st) -> float:
        return dock_max_mm(st)

    def handover_pose(self, st) -> Pose:
        return (st.approach.x, st.approach.y, st.approach.theta)

    def _handover(self, agent: Agent, a: Action, now: float, attempt: int) -> None:
        target = self.handover_pose(self.plant.stations[a.station])
        self.record_handover(agent.phys, agent.role, a.station, target, now, attempt)

    def record_handover(self, rt: AgvRuntime, role: str, station: str, target: Pose, now: float,
                        attempt: int = 1) -> Handover:
        """Measure, keep and journal one hand-over (docking here, or an exchange's)."""
        truth = self.truth.poses().get(rt.name) if self.truth is not None else None
        fc = self.cfg.follower
        h = measure_handover(rt.name, role, station, now, rt.pose(now), target, truth,
                             fc.pos_tol_mm, fc.heading_tol_rad, attempt)
        self.handovers.append(h)
        self.journal.write("handover", now, **h.journal_fields())
        return h

    def _run(self, agent: Agent, a: Action, now: float) -> None:
        phys = agent.phys
        if getattr(phys, "node_level", False) and a.kind != "op":
            self._run_vehicle_action(agent, a, now)
            return
        if a.kind == "move":
            self.run_move(agent, a, now)
        elif a.kind in ("dock", "undock"):
            seq = agent.dock
            seq.step(now)
            if not seq.done:
                return
            if not seq.ok:
                self.fail(now, f"{phys.name} ({agent.role}): {seq.error}")
                return
            self.finish_action(agent, a, now)
        elif a.kind == "op":
            res = agent.station_run.poll(now)
            if res.status is OpStatus.FAILED:
                self._station_failed(agent, a, now, res.error)
                return
            if res.status is OpStatus.DONE:
                self._end_op(agent, a, now)

    def run_move(self, agent: Agent, a: Action, now: float) -> None:
        phys = agent.phys
        f = agent.follower
        pose = phys.pose(now)
        if pose is None or phys.est.stale(now):
            phys.halt(now)  # no trustworthy pose: stand still rather than drive blind
            agent.waiting_for = "pose estimate"
            return
        if phys.drive_dropped(now):
            self.journal.write("event", now, agv=phys.name, code="DRIVE_DROPPED", fw_state=phys.fw_state,
                               why="the firmware stopped the wheels without an event (lost on the radio?)")
            self._on_mode_change(phys, now)
            return
        if a.exclusive:
            if not getattr(a, "_alone", False):
                # An AGV standing where the move must end (it may be waiting there for the
                # plan to go on) has to leave first: the others keep to the plan meanwhile.
                a._goal_wait = self._goal_occupant(agent, a, now)
                if a._goal_wait is not None:
                    phys.halt(now)
                    agent.held = True
                    agent.waiting_for = f"{a._goal_wait} to leave the end of this move (it runs alone)"
                    # A wait like any other: a ring of such waits is broken by a move alone.
                    agent.blocked_by = next((o.role for o in self.agents.values()
                                             if o.phys.name == a._goal_wait), None)
                    return
                # Wait for the others to stand still, then take a path of its own around them.
                if self._moving_others(agent):
                    phys.halt(now)
                    agent.held = True
                    agent.waiting_for = "the plant to stand still (this move runs alone)"
                    return
                if not self._go_alone(agent, a, now, pose):
                    return
                f = agent.follower
            unmet = []  # nobody else moves meanwhile: the plan's dependencies do not apply
        else:
            unmet = self.unmet(a)
        agent.blocked_by = None
        hold_s = None
        hold_tau = None
        if unmet:
            j = min(d.waypoint for d in unmet)
            j = min(j, len(a.waypoint_s) - 1)
            hold_s, hold_tau = a.waypoint_s[j], a.waypoint_t[j]
            d = next(d for d in unmet if d.waypoint == j)
            agent.waiting_for = f"{d.agv} to get past it on its way"
            agent.blocked_by = d.agv
        paused = self.operator_hold or (self.paused_by is not None and self.paused_by != agent.role)
        if (paused or (not a.exclusive and self._alone_running(agent) is not None)) and f.state == "track":
            # Plant-wide pause (battery exchange) or another AGV's move alone: stop where
            # the reference is now.
            hold_s = f.s_ref if hold_s is None else min(hold_s, f.s_ref)
            hold_tau = f.tau if hold_tau is None else min(hold_tau, f.tau)
        entry_ok = True
        if f.lane is not None and f.state == "lane" and f.lane_phase == "mouth" and not a.exclusive:
            why = self._entry_blocker(agent, a)
            if why:
                entry_ok = False
                agent.waiting_for = why
            if paused or self._alone_running(agent) is not None:
                entry_ok = False
        agent.held = hold_s is not None or not entry_ok
        left, right = f.step(now, pose, hold_s=hold_s, hold_tau=hold_tau, entry_ok=entry_ok)
        if self.protective_stop(agent, now, pose, left, right):
            return
        phys.drive(now, left, right)
        if f.done:
            phys.halt(now)
            if not f.within_tolerance:
                self.journal.write("event", now, agv=phys.name, code="APPROACH_OUT_OF_TOLERANCE",
                                   station=a.station, error_mm=round(f.final_error[0], 1),
                                   error_deg=round(math.degrees(f.final_error[1]), 2))
            self.finish_action(agent, a, now)

    def protective_stop(self, agent: Agent, now: float, pose: Pose, left: float, right: float) -> bool:
        """Hold an AGV whose next command would close on another AGV faster than it can
        brake (protective_stop.py); journaled once per episode. True while it holds."""
        phys = agent.phys
        others = {}
        for rt in self.agvs.values():
            if rt is not phys and (p := rt.pose(now)) is not None:
                others[rt.name] = (p, (rt.limiter.left + rt.limiter.right) / 2.0)
        blocker = blocking_agv(pose, left, right, others, self.plant.limits.footprint_mm,
                               self.plant.limits.accel_mm_s2)
        if blocker is None:
            agent.protective_by = None
            return False
        if agent.protective_by != blocker:
            near = others[blocker][0]
            self.journal.write("event", now, agv=phys.name, code="PROTECTIVE_STOP", role=agent.role,
                               near=blocker, dist_mm=round(math.hypot(near[0] - pose[0], near[1] - pose[1]), 1))
        agent.protective_by = blocker
        phys.halt(now)
        agent.held = True
        agent.waiting_for = f"{blocker} too close ahead (protective stop)"
        return True

    def _go_alone(self, agent: Agent, a: Action, now: float, pose: Pose) -> bool:
        """Replace a move's planned path by one from where the AGV stands, around the standing
        AGVs (the planner's roadmap), to the same end. False (and the run fails) if none."""
        
        phys = agent.phys
        view = planning_plant(self.plant)
        if self._roadmap is None:
            self._roadmap = Roadmap(view)
        r = self.plant.limits.footprint_mm + 60.0
        blockers = [(p[0], p[1], r) for rt in self.agvs.values()
                    if rt is not phys and (p := rt.pose(now)) is not None]
        try:
            if a.station in self.plant.stations:
                path = timed_path_to(view, self._roadmap, pose, a.station, blockers)
            else:
                path = timed_path_to_pose(view, self._roadmap, pose, a.path.end, blockers)
        except NoPath as exc:
            self.fail(now, f"{phys.name} ({agent.role}): its move to {a.station or 'its park place'} has no "
                            f"safe timing in the plan and no free path around the standing AGVs either "
                            f"({exc}). {self._resume_hint()}")
            return False
        a.path = path
        a._alone = True
        agent.follower = self._follower(path, a.station, phys)
        self.journal.write("event", now, agv=phys.name, code="MOVE_ALONE", role=agent.role,
                           to=a.station or "park", length_mm=round(path.length),
                           why=getattr(a, "_alone_why", "no collision-free timing in the plan"))
        return True

    # ------------------------------------------------- VDA 5050 vehicles (vda_agv.py)
    def _vehicle_ready(self, agent: Agent, now: float) -> bool:
        """A vehicle offline or with stale state gets nothing new (the others are held by
        their dependencies on it); back, it takes the rest of its leg from where it stands."""
        phys = agent.phys
        if not phys.ready:
            if not getattr(agent, "_offline", False):
                agent._offline = True
                self.journal.write("event", now, agv=phys.name, code="VEHICLE_OFFLINE",
                                   connection=phys.edge.connection, role=agent.role)
            agent.waiting_for = f"{phys.name} to be online again ({phys.edge.connection})"
            return False
        if getattr(agent, "_offline", False):
            agent._offline = False
            self.journal.write("event", now, agv=phys.name, code="VEHICLE_ONLINE", role=agent.role)
        a = agent.current
        if a is not None and a.state == "running" and a.kind != "op" and phys.order_lost:
            if a.kind == "dock":
                phys.dock(a.station, self._approach(a.station), a._attempt)
            else:
                phys.resume_leg()
        return True

    def _approach(self, station: str) -> Pose:
        ap = self.plant.stations[station].approach
        return (ap.x, ap.y, ap.theta)

    def _vehicle_release(self, agent: Agent, a: Action) -> int:
        """How many of the leg's nodes may be driven now: up to the first waypoint whose
        dependencies are not met (the lane itself is the dock action's, gated as for any
        AGV); none further during a plant-wide pause or another AGV's move alone."""
        node_of = a._node_of
        n = len(a._nodes)
        if self.operator_hold or (self.paused_by is not None and self.paused_by != agent.role) \
                or self._alone_running(agent) is not None:
            return max(1, agent.phys.node_reached + 1)
        if a.exclusive:
            unmet = []
        else:
            unmet = self.unmet(a)
        if unmet:
            j = min(min(d.waypoint for d in unmet), len(node_of) - 1)
            d = next(d for d in unmet if d.waypoint == j)
            agent.waiting_for = f"{d.agv} to get past it on its way"
            agent.blocked_by = d.agv
            n = min(n, node_of[j] + 1)      # it may reach that waypoint, not leave it
        return max(1, n)

    def _start_vehicle_action(self, agent: Agent, a: Action, now: float) -> None:
        phys = agent.phys
        if a.kind == "move":
            # Nodes where the plan may hold it, and where the others wait for it to get.
            fixed = {d.waypoint for d in a.deps} | {
                d.reached for o in self.agents.values() for x in o.actions for d in x.deps
                if d.agv == agent.role and d.leg == a.leg_index}
            a._nodes, a._node_of = leg_nodes(f"{agent.role}-leg{a.leg_index}", a.path, a.waypoint_t,
                                             fixed)
            self.journal.write("task_start", now, task=f"{agent.role}.leg{a.leg_index}", kind="move",
                               agv=phys.name, role=agent.role, station=a.station)
            if a.exclusive and self._moving_others(agent):
                phys.start_leg(a._nodes, 1)
                return
            phys.start_leg(a._nodes, self._vehicle_release(agent, a))
        elif a.kind == "dock":
            # The vehicle drives from the lane mouth into the approach pose itself (straight
            # along the lane axis) and hands over to its firmware there: the hand-over is
            # measured when its state says it reached the approach node.
            a._attempt, a._handover_at = 1, None
            phys.dock(a.station, self._approach(a.station), a._attempt)
        elif a.kind == "undock":
            st = self.plant.stations[a.station]
            mouth = st.approach.offset(-MOUTH_MM)
            pose = phys.pose(now) or self._approach(a.station)
            a._nodes = [Waypoint(f"{agent.role}-out{a.index}", pose[0], pose[1]),
                        Waypoint(f"{agent.role}-mouth{a.index}", mouth.x, mouth.y)]
            phys.start_leg(a._nodes, 2)
        elif a.kind == "op":
            self._start_op(agent, a, now)

    def _run_vehicle_action(self, agent: Agent, a: Action, now: float) -> None:
        phys = agent.phys
        why = phys.gave_up if a.kind in ("move", "undock") else None
        if why:
            # The vehicle gave its leg up (its commands failed): from where it stands once
            # more, as a direct AGV's undock is retried; then the run stops saying why.
            tries = getattr(a, "_vehicle_retries", 0) + 1
            a._vehicle_retries = tries
            self.journal.write("event", now, agv=phys.name, code="VEHICLE_LEG_RETRY", role=agent.role,
                               why=why, attempt=tries)
            if tries > self.cfg.max_dock_attempts:
                self.fail(now, f"{phys.name} ({agent.role}): its {a.label} failed "
                                f"{tries - 1} times (last: {why}). {self._resume_hint()}")
                return
            phys.resume_leg()
            return
        if a.kind == "move":
            agent.blocked_by = None
            if a.exclusive and self._moving_others(agent) and phys.node_reached < 1:
                agent.held = True
                agent.waiting_for = "the plant to stand still (this move runs alone)"
                return
            want = self._vehicle_release(agent, a)
            phys.release(want)
            agent.held = want < len(a._nodes) and phys.node_reached >= want - 1 and phys.wheels_idle
            if phys.leg_done:
                self.finish_action(agent, a, now)
        elif a.kind == "dock":
            # A vehicle that gave up on its way to the approach node failed this attempt.
            status = "FAILED" if phys.gave_up else phys.dock_status()
            if a._handover_at != a._attempt and phys.node_reached >= 1:
                a._handover_at = a._attempt
                self._handover(agent, a, now, a._attempt)
            if status == "FINISHED":
                phys.docked_at = a.station
                self.journal.write("event", now, agv=phys.name, code="DOCKED", station=a.station)
                self.finish_action(agent, a, now)
            elif status == "FAILED":
                why = "; ".join(str(e.get("errorDescription", e.get("errorType")))
                                for e in phys.edge.errors) or "finePositioning FAILED"
                if self._dock_failed(agent, a, now, why):
                    return
                # The vehicle backs out of the lane and comes straight in again (its bridge).
                a._attempt += 1
                phys.dock(a.station, self._approach(a.station), a._attempt)
        elif a.kind == "undock":
            if phys.leg_done:
                phys.docked_at = None
                self.journal.write("event", now, agv=phys.name, code="UNDOCKED", station=a.station)
                self.finish_action(agent, a, now)

    def _dock_failed(self, agent: Agent, a: Action, now: float, why: str) -> bool:
        """Journal a failed dock; True (and the run fails) when it was the last attempt."""
        phys = agent.phys
        self.journal.write("event", now, agv=phys.name, code="DOCK_FAILED", station=a.station,
                           attempt=a._attempt, why=why)
        if a._attempt < self.cfg.max_dock_attempts:
            return False
        self.fail(now, f"{phys.name} ({agent.role}): docking at {a.station} failed "
                        f"{a._attempt} times (last: {why}); the AGV is stopped in front of "
                        f"the station")
        return True

    def _resume_hint(self) -> str:
        return f"Fix the cause, then continue with `pipeless run --resume {self.journal.path}`"

    def _task_fields(self, agent: Agent, a: Action) -> dict:
        return {"task": a.task_id, "piece": a.piece, "layer": a.layer, "op": a.op,
                "station": a.station, "agv": agent.phys.name, "role": agent.role}

    def _start_op(self, agent: Agent, a: Action, now: float) -> None:
        st = self.plant.stations[a.station]
        kw: dict = {"positions": self.positions}
        if a.op == "fill":
            detail = getattr(a.task, "detail", None) or {}
            layer = self.recipe_layers.get((a.piece, a.layer), {})
            vols = {c: ml for c, ml in layer.items() if c in st.colours}
            if not vols and detail.get("ml"):
                ml = detail["ml"]
                vols = dict(ml) if isinstance(ml, dict) else {st.colours[0]: float(ml)}
            kw["volumes"] = vols
            kind = "fill"
        elif a.op == "mix":
            kind = "mix"
        elif a.op in ("pickup", "store"):
            kind = "pickup" if a.op == "pickup" else "dropoff"
            kw["slot"] = self.slots.get(a.piece, 1)
            if a.op == "pickup":
                prev = agent.actions[a.index - 1] if a.index else None
                kw["docked_before"] = bool(prev is not None and prev.kind == "op")
        else:  # a planned exchange slot: the executor decides from telemetry (see _end_op)
            a.state, a.ended_at = "done", now
            return
        if (a.op, a.station) in self.skip_steps.get((a.piece, a.layer), set()):
            # Done before the interruption (journal); do not pour the paint twice.
            self.journal.write("task_end", now, **self._task_fields(agent, a), ok=True, skipped=True)
            self.finish_action(agent, a, now)
            return
        steps = build_steps(st, kind, **kw)
        agent.station_run = StationRun(st.name, kind, steps, self.stations)
        agent.station_run.start(now)
        self.journal.write("task_start", now, **self._task_fields(agent, a))
        self.task_log.append({"role": agent.role, "agv": agent.phys.name, "task": a.task_id, "op": a.op,
                              "station": a.station, "piece": a.piece, "layer": a.layer,
                              "start": now, "end": None,
                              "planned_start": getattr(a.task, "start", a.planned_start),
                              "planned_end": getattr(a.task, "end", a.planned_end)})

    def _end_op(self, agent: Agent, a: Action, now: float, journal_end: bool = True,
                exchange: bool = True) -> None:
        phys = agent.phys
        if journal_end:
            self.journal.write("task_end", now, **self._task_fields(agent, a), ok=True)
        for rec in reversed(self.task_log):
            if rec["task"] == a.task_id and rec["end"] is None:
                rec["end"] = now
                break
        if a.op == "pickup":
            agent.vessel = a.piece
            self.vessels[a.piece] = {"at": f"agv:{phys.name}", "slot": None}
            self.journal.write("vessel", now, piece=a.piece, at=f"agv:{phys.name}")
        elif a.op == "store" and not completes_layer(a.task):
            agent.vessel = None
            slot = self.slots.get(a.piece, 1)
            self.vessels[a.piece] = {"at": "storage", "slot": slot}
            self.journal.write("vessel", now, piece=a.piece, at="storage", slot=slot, recovered_from=phys.name)
            self.journal.sync()
        elif a.op == "store":
            agent.vessel = None
            slot = self.slots.get(a.piece, 1)
            self.vessels[a.piece] = {"at": "storage", "slot": slot}
            self.journal.write("vessel", now, piece=a.piece, at="storage", slot=slot)
            self.layers_done.add((a.piece, a.layer))
            self.store_done_at[(a.piece, a.layer)] = now
            self.storage_slots.layer_stored(a.piece, a.layer, now)
            self.journal.write("layer_done", now, piece=a.piece, layer=a.layer)
            self.journal.sync()
        self.finish_action(agent, a, now)
        get_out = bool((getattr(a.task, "detail", None) or {}).get("get_out"))  # a resume's put-back
        if a.op == "store" and self.cfg.battery_exchange and exchange and not get_out:
            self._maybe_exchange(agent, now)

    def _station_failed(self, agent: Agent, a: Action, now: float, error: str) -> None:
        """A station step failed or timed out: journal where the vessel is and end the run.

        The storage crane moves the vessel in the middle of a pick-up / drop-off (steps 3-5
        of 7 hold it in the crane; see stations/sequence.py); the journal keeps the place it
        will be resumed from, and the message tells the operator what to do with it."""
        phys = agent.phys
        run = agent.station_run
        i = run.step_index if run is not None else 0
        n = len(run.steps) if run is not None else 0
        slot = self.slots.get(a.piece, 1)
        self.journal.write("task_end", now, **self._task_fields(agent, a), ok=False, error=error,
                           failed_step=i + 1, steps=n)
        if a.op == "pickup":
            if i >= n - 1:    # only raising the empty crane failed: the vessel is on the AGV
                self._end_op(agent, a, now, journal_end=False)
                where = f"on {phys.name}, docked at {a.station}"
            elif i >= 3:
                where = (f"in the {a.station} crane; put it back into slot {slot} before resuming "
                         f"(the journal has it there)")
            else:
                where = f"in slot {slot} of {a.station}"
        elif a.op == "store":
            if i >= n - 1:    # the vessel is down in its slot: the layer is stored
                self._end_op(agent, a, now, journal_end=False, exchange=False)
                where = f"in slot {slot} of {a.station} (layer {a.layer + 1} stored)"
            elif i >= 3:
                where = (f"in the {a.station} crane; put it back onto {phys.name} before resuming "
                         f"(the journal has it there)")
            else:
                where = f"on {phys.name}, docked at {a.station}"
        else:
            where = f"on {phys.name}, docked at {a.station}"
        self.journal.write("event", now, agv=phys.name, code="STATION_FAILED", station=a.station, op=a.op,
                           piece=a.piece, layer=a.layer, step=i + 1, error=error, vessel=where)
        self.fail(now, f"{error}. The vessel of {a.piece} is {where}. {self._resume_hint()}")

    def finish_action(self, agent: Agent, a: Action, now: float) -> None:
        a.state, a.ended_at = "done", now
        if a.kind == "move":
            self.journal.write("task_end", now, task=f"{agent.role}.leg{a.leg_index}", kind="move",
                               agv=agent.phys.name, role=agent.role, station=a.station, ok=True)

    def fail(self, now: float, message: str) -> None:
        self.stop(now, "failed", message)

    # --------------------------------------------------------------- battery
    def _maybe_exchange(self, agent: Agent, now: float) -> None:
        if self.exchange is not None or agent.finished or getattr(agent.phys, "node_level", False):
            return   # a VDA 5050 vehicle charges under its own master's rules, not by exchange
        pct = agent.phys.battery_pct
        if pct is None or pct >= self.cfg.exchange_below_pct:
            return
        remaining_moves = any(x.kind in ("move", "undock") for x in agent.actions[agent.idx:])
        if not remaining_moves:
            return
        choice = pick_exchange(self, agent)
        if choice is None:
            self.journal.write("event", now, agv=agent.phys.name, code="EXCHANGE_IMPOSSIBLE",
                               battery=pct, why="no charged spare AGV at a charger or no free charger")
            return
        spare, free_charger = choice
        self.paused_by = agent.role
        self.exchange = Exchange(self, agent, spare, free_charger, now)
        self.journal.write("event", now, agv=agent.phys.name, code="EXCHANGE_START", battery=round(pct, 1),
                           spare=spare.name, charger=free_charger)

    def end_exchange(self, now: float, record: dict) -> None:
        self.exchanges.append(record)
        self.exchange = None
        self.paused_by = None

    # ----------------------------------------------------------------- links
    def _check_links(self, now: float) -> None:
        for phys in self.agvs.values():
            if phys.name in self.lost or phys.dead_since is None:
                continue
            if phys.client.dead or now - phys.dead_since >= phys.client.link_timeout:
                self.lost[phys.name] = now
                roles = [r for r, a in self.agents.items() if a.phys is phys and not a.finished]
                self._alone_ready.difference_update(roles)  # a lost AGV reserves nothing
                self.journal.write("event", now, agv=phys.name, code="LINK_LOST",
                                   error=str(phys.client.error or "no frames"), roles=roles)

    def _check_end(self, now: float) -> None:
        active = [a for a in self.agents.values() if a.phys.name not in self.lost]
        if all(a.finished for a in self.agents.values()):
            self.stop(now, "completed", "all pieces finished")
            return
        self._break_wait_cycle(now, active)
        if self.done:
            return
        # Deadlock: nobody has started or finished an action for a long time and every
        # unfinished AGV is waiting for another one. End with the wait-for list.
        marks = tuple((a.idx, a.current.state if a.current else "") for a in active)
        if marks != self._progress_mark or self.operator_hold:  # a pause is no deadlock
            self._progress_mark, self._progress_t = marks, now
        elif now - self._progress_t > DEADLOCK_S and all(
                a.finished or a.current.state == "pending" or a.held for a in active):
            waits = "; ".join(f"{a.role} waits for {a.waiting_for or a.current.label}"
                              for a in active if not a.finished)
            self.stop(now, "failed", f"no AGV could proceed for {DEADLOCK_S:.0f} s (the plan's dependency "
                                     f"graph holds every AGV): {waits}. {self._resume_hint()}")
            return
        if not self.lost:
            return
        # Some AGV is lost: the others go on as far as the dependency graph lets them.
        can_move = False
        for a in active:
            cur = a.current
            if cur is None:
                continue
            if cur.state == "running" and not (cur.kind == "move" and a.held and a.phys.wheels_idle):
                can_move = True
            elif cur.state == "pending" and not a.waiting_for:
                can_move = True
        if can_move:
            self.stall_since = None
            return
        if self.stall_since is None:
            self.stall_since = now
        elif now - self.stall_since >= STALL_END_S:
            names = ", ".join(f"{n} (at t={t:.1f} s)" for n, t in self.lost.items())
            self.stop(now, "stopped",
                      f"link lost to {names}; its firmware watchdog stopped it and the other AGVs "
                      f"are waiting for it. Fix the link, then continue with "
                      f"`pipeless run --resume {self.journal.path}`")

    def _wait_cycle(self, active: list[Agent]) -> list[Agent]:
        """AGVs that wait for each other in a ring (each stands still and waits for the
        next one's progress): nobody in it can ever move. [] if there is none."""
        by_role = {a.role: a for a in active if not a.finished}

        def waiting(a: Agent) -> bool:
            cur = a.current
            stopped = a.held and max(abs(a.phys.limiter.left), abs(a.phys.limiter.right)) < 5.0
            return bool(a.blocked_by) and (cur.state == "pending" or stopped)

        for first in by_role.values():
            chain: list[Agent] = []
            a = first
            while a is not None and a not in chain and waiting(a):
                chain.append(a)
                a = by_role.get(a.blocked_by)
            if a is not None and a in chain:
                return chain[chain.index(a):]
        return []

    def _break_wait_cycle(self, now: float, active: list[Agent]) -> None:
        """A ring of AGVs waiting for each other (a plan whose dependency graph has a cycle,
        e.g. around a move the router could not time) is broken by running one move of
        the ring alone: the others stand still and it takes a free path around them."""
        cycle = self._wait_cycle(active)
        key = tuple(sorted((a.role, a.idx) for a in cycle))
        if not cycle:
            self._cycle, self._cycle_since = (), None
            return
        if key != self._cycle:
            self._cycle, self._cycle_since = key, now
            return
        if now - self._cycle_since < CYCLE_S:
            return
        waits = "; ".join(f"{a.role} waits for {a.waiting_for or a.blocked_by}" for a in cycle)
        if len(self.cycle_breaks) >= MAX_CYCLE_BREAKS:
            self.fail(now, f"the AGVs {', '.join(a.role for a in cycle)} wait for each other "
                            f"({waits}) and {len(self.cycle_breaks)} moves alone did not untangle the plan. "
                            f"{self._resume_hint()}")
            return
        # Only a wait on the plan's leg dependencies can be lifted (a move alone needs no
        # timing); waits on the station order are physical (a lane is occupied).
        lift = [a for a in cycle if not a.current.exclusive and self.unmet(a.current)]
        if not lift:
            self.fail(now, f"the AGVs {', '.join(a.role for a in cycle)} wait for each other ({waits}); "
                            f"no move of them can run alone. {self._resume_hint()}")
            return
        pick = next((a for a in lift if a.current.kind == "move"), lift[0])
        cur = pick.current
        cur.exclusive = True
        cur._alone_why = f"breaks the wait-for cycle {waits}"
        rec = {"t": now, "role": pick.role, "action": cur.label, "cycle": [a.role for a in cycle]}
        self.cycle_breaks.append(rec)
        self.journal.write("event", now, agv=pick.phys.name, code="WAIT_CYCLE_BROKEN", role=pick.role,
                           action=cur.label, cycle=rec["cycle"], waits=waits)
        self._cycle, self._cycle_since = (), None
