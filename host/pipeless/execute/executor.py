"""The event-driven executor: runs a Plan on a plant, following the action dependency graph.

Step-driven: `step(now)` is called every tick by the run loop (after the AGV clients have
been stepped, before the simulator advances). It

* feeds each AGV's telemetry and the camera's fixes into the pose estimators;
* for each AGV (a *role* of the plan, driven by a physical AGV that can change at a
  battery exchange) advances its current action:
    move    MoveFollower along the planned trajectory; holds before a waypoint whose
            dependencies are not met yet; ends on the approach pose within tolerance;
    dock    firmware DOCK; a failed dock is backed out and retried from the approach pose
            (bounded), then the run stops with a clear message;
    undock  firmware UNDOCK;
    op      the station operation (StationRun on the station driver) starts when DOCKED
            has arrived and ends when the PLC reports the last step done;
* runs battery exchanges (seed ch. 6) when telemetry shows an AGV below the threshold at
  storage with no vessel aboard: plant-wide pause, the low AGV goes to a free charger and
  the charged spare takes over its role;
* notices dead links: the firmware watchdog stops that AGV; the others keep going until
  their dependencies on it hold them, and the run ends "stopped" with a resumable journal;
* writes the journal and collects the figures of the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

from ..control import FollowerConfig, MoveFollower, TimedPath
from ..control.geometry import Pose2, distance, wrap
from ..planning.plant import Plant
from ..stations import StationDriver, StationRun, build_steps
from ..stations.base import OpStatus
from .actions import Action
from .agv_runtime import AgvRuntime, ground_truth_error
from .departure import undock_distance, with_entry
from .journal import Journal

CONTROL_PERIOD_S = 0.05
POSE_SAMPLE_S = 0.5
MAX_DOCK_ATTEMPTS = 3
DEADLOCK_S = 240.0         # no action started or ended for this long, all waiting: deadlock
STALL_END_S = 8.0          # nothing can move for this long after a failure: end the run


class RunStopped(Exception):
    """The run cannot go on (message says why and how to resume)."""


@dataclass
class Handover:
    agv: str
    role: str
    station: str
    t: float
    est_pos_mm: float
    est_head_deg: float
    pos_mm: float | None = None       # ground truth (simulation only)
    head_deg: float | None = None
    within: bool = True
    attempt: int = 1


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
    dock_attempts: int = 0
    substate: str = ""                # dock: "" | backing | reapproach
    waiting_for: str = ""             # why the next action has not started (display)
    held: bool = False                # a move is held at a dependency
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
            return "done"
        if a.state == "running":
            extra = " (held)" if self.held else ""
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
    def __init__(self, plant: Plant, actions: dict[str, list[Action]], agvs: dict[str, AgvRuntime],
                 roles: dict[str, str], stations: StationDriver, journal: Journal,
                 cfg: ExecConfig | None = None, truth: Callable[[], dict[str, Pose2]] | None = None,
                 vessels: dict[str, dict] | None = None, slots: dict[str, int] | None = None,
                 layers_done: set | None = None, recipe_layers: dict | None = None,
                 spares: list[str] | None = None, positions: dict | None = None,
                 on_progress: Callable[[dict], None] | None = None) -> None:
        self.plant = plant
        self.cfg = cfg or ExecConfig(exchange_below_pct=plant.exchange_below_pct)
        self.agvs = agvs                      # physical name -> runtime
        self.agents = {role: Agent(role, agvs[phys], actions[role]) for role, phys in roles.items()}
        self.stations = stations
        self.journal = journal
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
        self._progress_mark: tuple = ()
        self._progress_t = 0.0
        self._next_ctrl = 0.0
        self._next_pose = 0.0
        self._next_progress = 0.0
        self.task_log: list[dict] = []        # actual task start/end for the Gantt
        self.min_sep: float = math.inf
        self.min_sep_pair: tuple[str, str] | None = None
        self.min_sep_t: float | None = None
        self.collisions = 0
        self._in_contact: set[tuple[str, str]] = set()
        self.trajectories: dict[str, list[tuple[float, float, float]]] = {n: [] for n in agvs}
        self.pose_errors: list[tuple[float, str, float]] = []  # (t, agv, |est - truth| mm)
        self.stop_latency: dict[str, float] = {}  # link death -> wheels stopped (truth), s
        self.rest_latency: dict[str, float] = {}
        self.killed: dict[str, float] = {}        # AGV -> plant time its link was killed (faults)
        for agent in self.agents.values():
            agent.vessel = next((p for p, v in self.vessels.items() if v.get("at") == f"agv:{agent.phys.name}"), None)

    # ------------------------------------------------------------------ public
    @property
    def done(self) -> bool:
        return self.status != "running"

    def step(self, now: float) -> None:
        if self.done:
            return
        if self.started_at is None:
            self.started_at = now
        for phys in self.agvs.values():
            for ev in phys.ingest(now):
                self.journal.write("event", now, agv=phys.name, code=ev.name, detail=ev.detail,
                                   ref_seq=ev.ref_seq)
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
            self._check_end(now)
        self._sample(now)
        if self.on_progress and now >= self._next_progress:
            self._next_progress = now + 1.0
            self.on_progress(self.progress(now))

    def on_camera(self, agv: str, t_capture: float, pose: Pose2) -> None:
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
    def _reached(self, role: str, leg_index: int, k: int) -> bool:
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

    def _unmet(self, action: Action) -> list:
        return [d for d in action.deps if not self._reached(d.agv, d.leg, d.reached)]

    def _after_met(self, action: Action) -> str:
        for role, idx in action.after:
            other = self.agents.get(role)
            if other is not None and other.actions[idx].state != "done":
                return f"{role}: {other.actions[idx].label}"
        return ""

    def _moving_others(self, agent: Agent) -> list:
        return [o for o in self.agents.values() if o is not agent and o.current is not None
                and o.current.state == "running" and o.current.kind in ("move", "dock", "undock")
                and not (o.held and max(abs(o.phys.limiter.left), abs(o.phys.limiter.right)) < 5.0)]

    def _can_start(self, agent: Agent, a: Action, now: float) -> str:
        """'' if the action may start now, else why not."""
        if self.paused_by is not None and self.paused_by != agent.role and a.kind != "op":
            return f"plant paused for the battery exchange of {self.paused_by}"
        # A transit the router could not time safely runs alone (the others wait).
        if a.kind != "op":
            for o in self._moving_others(agent):
                if o.current.exclusive:
                    return f"{o.role}'s unrouted move to finish"
            if a.exclusive and self._moving_others(agent):
                return "the plant to stand still (this move has no collision-free timing in the plan)"
        unmet = [d for d in self._unmet(a) if d.waypoint == 0]
        if unmet:
            d = unmet[0]
            return f"{d.agv} to pass waypoint {d.reached} of its leg {d.leg}"
        why = self._after_met(a)
        if why:
            return why
        if a.kind == "op" and a.op == "pickup" and a.layer:
            t_store = self.store_done_at.get((a.piece, a.layer - 1))
            if t_store is None and (a.piece, a.layer - 1) not in self.layers_done:
                return f"layer {a.layer - 1} of {a.piece} back in storage"
            if t_store is not None and now < t_store + self.plant.hardening_s:
                return f"hardening of {a.piece} until t={t_store + self.plant.hardening_s:.0f} s"
        return ""

    # ---------------------------------------------------------------- actions
    def _advance(self, agent: Agent, now: float) -> None:
        for _ in range(4):  # several instant actions may complete in one control step
            a = agent.current
            if a is None:
                return
            if a.state == "pending":
                why = self._can_start(agent, a, now)
                agent.waiting_for = why
                if why:
                    if agent.phys.client.connected and not agent.phys.wheels_idle:
                        agent.phys.halt(now)
                    return
                self._start(agent, a, now)
            if a.state == "running":
                self._run(agent, a, now)
            if a.state in ("done", "skipped"):
                agent.idx += 1
                agent.follower = None
                agent.cmd = None
                agent.station_run = None
                agent.held = False
                continue
            return

    def _start(self, agent: Agent, a: Action, now: float) -> None:
        a.state, a.started_at = "running", now
        phys = agent.phys
        if a.kind == "move":
            if a.station in self.plant.stations and not getattr(a, "_entry", False):
                a.path = with_entry(a.path, self.plant.stations[a.station], self.plant.limits.accel_mm_s2)
                a._entry = True
            cfg = self.cfg.follower if a.station in self.plant.stations else self.cfg.park_follower
            agent.follower = MoveFollower(a.path, phys.limiter, self._for_link(cfg, phys))
            self.journal.write("task_start", now, task=f"{agent.role}.leg{a.leg_index}", kind="move",
                               agv=phys.name, role=agent.role, station=a.station)
        elif a.kind == "dock":
            agent.dock_attempts = 1
            self._handover(agent, a, now)
            self._send_dock(agent, a, now)
        elif a.kind == "undock":
            st = self.plant.stations[a.station]
            # Back out to the lane mouth, where the plan's next move starts (departure.py).
            agent.cmd = phys.back_out(undock_distance(st))
        elif a.kind == "op":
            self._start_op(agent, a, now)

    def _for_link(self, cfg: FollowerConfig, phys: AgvRuntime) -> FollowerConfig:
        """A slow radio (commands arriving 0.1 s and more late) makes the same gains
        overshoot: soften them and slow the final approach in proportion."""
        rtt = phys.client.stats.rtt_mean if phys.client.stats.rtt_samples else 0.0
        if not rtt or rtt < 0.12:
            return cfg
        from dataclasses import replace as _r
        k = min(1.0, 0.12 / rtt)
        return _r(cfg, k_theta=cfg.k_theta * k, k_x=cfg.k_x * k, align_gain=cfg.align_gain * k,
                  final_speed_mm_s=max(25.0, cfg.final_speed_mm_s * k), final_turn_rad_s=cfg.final_turn_rad_s * k,
                  settle_s=cfg.settle_s + 2 * rtt, final_timeout_s=cfg.final_timeout_s * 2)

    def _send_dock(self, agent: Agent, a: Action, now: float) -> None:
        st = self.plant.stations[a.station]
        agent.cmd = agent.phys.command("DOCK", max_distance_mm=self._dock_max(st))
        agent.substate = ""

    def _dock_max(self, st) -> float:
        return st.lane_mm + 200

    def _handover_pose(self, st) -> Pose2:
        return (st.approach.x, st.approach.y, st.approach.theta)

    def _handover(self, agent: Agent, a: Action, now: float) -> None:
        st = self.plant.stations[a.station]
        target = self._handover_pose(st)
        est = agent.phys.pose(now) or target
        h = Handover(agent.phys.name, agent.role, a.station, now, distance(est, target),
                     math.degrees(abs(wrap(est[2] - target[2]))), attempt=agent.dock_attempts)
        if self.truth is not None:
            tp = self.truth().get(agent.phys.name)
            if tp is not None:
                d, hd = ground_truth_error(tp, target)
                h.pos_mm, h.head_deg = d, math.degrees(hd)
        tol_p, tol_h = self.cfg.follower.pos_tol_mm, math.degrees(self.cfg.follower.heading_tol_rad)
        p, hd = (h.pos_mm, h.head_deg) if h.pos_mm is not None else (h.est_pos_mm, h.est_head_deg)
        h.within = p <= tol_p and hd <= tol_h
        self.handovers.append(h)
        self.journal.write("handover", now, agv=h.agv, role=h.role, station=h.station,
                           pos_mm=round(p, 2), head_deg=round(hd, 3), est_pos_mm=round(h.est_pos_mm, 2),
                           est_head_deg=round(h.est_head_deg, 3), within=h.within, attempt=h.attempt)

    def _run(self, agent: Agent, a: Action, now: float) -> None:
        phys = agent.phys
        if a.kind == "move":
            self._run_move(agent, a, now)
        elif a.kind == "dock":
            self._run_dock(agent, a, now)
        elif a.kind == "undock":
            cmd = agent.cmd
            if cmd is not None and cmd.finished:
                if not cmd.ok:
                    agent.dock_attempts += 1
                    st = self.plant.stations[a.station]
                    pose = phys.pose(now)
                    if agent.dock_attempts <= self.cfg.max_dock_attempts and pose is not None \
                            and cmd.event in ("WATCHDOG_STOP", "MODE_CHANGE", "STOPPED", None):
                        # Stopped on the way out (e.g. the watchdog during a radio gap): finish
                        # the reverse from where it stands.
                        mouth = st.approach.offset(-(undock_distance(st) - st.lane_mm))
                        left = max(0.0, (pose[0] - mouth.x) * math.cos(st.approach.theta)
                                   + (pose[1] - mouth.y) * math.sin(st.approach.theta))
                        self.journal.write("event", now, agv=phys.name, code="UNDOCK_RETRY",
                                           why=str(cmd.error or cmd.event), remaining_mm=round(left))
                        agent.cmd = phys.back_out(max(50.0, left))
                        return
                    self._fail(now, f"{phys.name} ({agent.role}): undocking from {a.station} failed: "
                                    f"{cmd.error or cmd.event}")
                    return
                agent.dock_attempts = 0
                phys.docked_at = None
                self.journal.write("event", now, agv=phys.name, code="UNDOCKED", station=a.station)
                self._finish(agent, a, now)
        elif a.kind == "op":
            res = agent.station_run.poll(now)
            if res.status is OpStatus.FAILED:
                self.journal.write("task_end", now, **self._task_fields(agent, a), ok=False, error=res.error)
                self._fail(now, f"{res.error}. The vessel of {a.piece} is on {phys.name} at {a.station}.")
                return
            if res.status is OpStatus.DONE:
                self._end_op(agent, a, now)

    def _run_move(self, agent: Agent, a: Action, now: float) -> None:
        phys = agent.phys
        f = agent.follower
        pose = phys.pose(now)
        if pose is None or phys.est.stale(now):
            phys.halt(now)  # no trustworthy pose: stand still rather than drive blind
            agent.waiting_for = "pose estimate"
            return
        unmet = self._unmet(a)
        hold_s = None
        hold_tau = None
        if unmet:
            j = min(d.waypoint for d in unmet)
            j = min(j, len(a.waypoint_s) - 1)
            hold_s, hold_tau = a.waypoint_s[j], a.waypoint_t[j]
            d = next(d for d in unmet if d.waypoint == j)
            agent.waiting_for = f"{d.agv} to pass waypoint {d.reached} of its leg {d.leg}"
        if self.paused_by is not None and self.paused_by != agent.role and f.state == "track":
            # Plant-wide pause (battery exchange): stop where the reference is now.
            hold_s = f.s_ref if hold_s is None else min(hold_s, f.s_ref)
            hold_tau = f.tau if hold_tau is None else min(hold_tau, f.tau)
        agent.held = hold_s is not None
        left, right = f.step(now, pose, hold_s=hold_s, hold_tau=hold_tau)
        phys.drive(now, left, right)
        if f.done:
            phys.halt(now)
            if not f.within_tolerance:
                self.journal.write("event", now, agv=phys.name, code="APPROACH_OUT_OF_TOLERANCE",
                                   station=a.station, error_mm=round(f.final_error[0], 1),
                                   error_deg=round(math.degrees(f.final_error[1]), 2))
            self._finish(agent, a, now)

    def _run_dock(self, agent: Agent, a: Action, now: float) -> None:
        phys = agent.phys
        st = self.plant.stations[a.station]
        if agent.substate == "":
            cmd = agent.cmd
            if cmd is None or not cmd.finished:
                return
            if cmd.ok:
                phys.docked_at = a.station
                self.journal.write("event", now, agv=phys.name, code="DOCKED", station=a.station)
                self._finish(agent, a, now)
                return
            why = cmd.error or f"{cmd.event} (detail {cmd.detail})"
            self.journal.write("event", now, agv=phys.name, code="DOCK_FAILED", station=a.station,
                               attempt=agent.dock_attempts, why=why)
            if agent.dock_attempts >= self.cfg.max_dock_attempts:
                self._fail(now, f"{phys.name} ({agent.role}): docking at {a.station} failed "
                                f"{agent.dock_attempts} times (last: {why}); the AGV is stopped in front of "
                                f"the station")
                return
            # Back out along the lane to the approach pose, then approach again.
            pose = phys.pose(now)
            target = (st.approach.x, st.approach.y, st.approach.theta)
            back = 0.0 if pose is None else max(0.0, (pose[0] - target[0]) * math.cos(target[2])
                                                 + (pose[1] - target[1]) * math.sin(target[2]))
            if back > 20.0:
                agent.cmd = phys.command("MOVE", distance_mm=-(back + 60.0), speed_mm_s=80)
                agent.substate = "backing"
            else:
                agent.substate = "reapproach"
                agent.follower = None
            return
        if agent.substate == "backing":
            if agent.cmd is not None and agent.cmd.finished:
                agent.substate = "reapproach"
                agent.follower = None
            return
        if agent.substate == "reapproach":
            pose = phys.pose(now)
            if pose is None:
                return
            if agent.follower is None:
                target = self._handover_pose(st)
                agent.follower = MoveFollower(TimedPath([(0.0, *target)]), phys.limiter, self.cfg.follower)
            left, right = agent.follower.step(now, pose)
            phys.drive(now, left, right)
            if agent.follower.done:
                phys.halt(now)
                agent.follower = None
                agent.dock_attempts += 1
                self._handover(agent, a, now)
                self._send_dock(agent, a, now)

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
            self._finish(agent, a, now)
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

    def _end_op(self, agent: Agent, a: Action, now: float) -> None:
        phys = agent.phys
        self.journal.write("task_end", now, **self._task_fields(agent, a), ok=True)
        for rec in reversed(self.task_log):
            if rec["task"] == a.task_id and rec["end"] is None:
                rec["end"] = now
                break
        if a.op == "pickup":
            agent.vessel = a.piece
            self.vessels[a.piece] = {"at": f"agv:{phys.name}", "slot": None}
            self.journal.write("vessel", now, piece=a.piece, at=f"agv:{phys.name}")
        elif a.op == "store":
            agent.vessel = None
            slot = self.slots.get(a.piece, 1)
            self.vessels[a.piece] = {"at": "storage", "slot": slot}
            self.journal.write("vessel", now, piece=a.piece, at="storage", slot=slot)
            self.layers_done.add((a.piece, a.layer))
            self.store_done_at[(a.piece, a.layer)] = now
            self.journal.write("layer_done", now, piece=a.piece, layer=a.layer)
            self.journal.sync()
        self._finish(agent, a, now)
        if a.op == "store" and self.cfg.battery_exchange:
            self._maybe_exchange(agent, now)

    def _finish(self, agent: Agent, a: Action, now: float) -> None:
        a.state, a.ended_at = "done", now
        if a.kind == "move":
            self.journal.write("task_end", now, task=f"{agent.role}.leg{a.leg_index}", kind="move",
                               agv=agent.phys.name, role=agent.role, station=a.station, ok=True)

    def _fail(self, now: float, message: str) -> None:
        self.stop(now, "failed", message)

    # --------------------------------------------------------------- battery
    def _maybe_exchange(self, agent: Agent, now: float) -> None:
        from .exchange import Exchange, pick_exchange

        if self.exchange is not None or agent.finished:
            return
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
                self.journal.write("event", now, agv=phys.name, code="LINK_LOST",
                                   error=str(phys.client.error or "no frames"), roles=roles)

    def _check_end(self, now: float) -> None:
        active = [a for a in self.agents.values() if a.phys.name not in self.lost]
        if all(a.finished for a in self.agents.values()):
            self.stop(now, "completed", "all pieces finished")
            return
        # Deadlock: nobody has started or finished an action for a long time and every
        # unfinished AGV is waiting for another one. End with the wait-for list.
        marks = tuple((a.idx, a.current.state if a.current else "") for a in active)
        if marks != self._progress_mark:
            self._progress_mark, self._progress_t = marks, now
        elif now - self._progress_t > DEADLOCK_S and all(
                a.finished or a.current.state == "pending" or a.held for a in active):
            waits = "; ".join(f"{a.role} waits for {a.waiting_for or a.current.label}"
                              for a in active if not a.finished)
            self.stop(now, "failed", f"no AGV could proceed for {DEADLOCK_S:.0f} s (the plan's dependency "
                                     f"graph holds every AGV): {waits}")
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

    # --------------------------------------------------------------- figures
    def _sample(self, now: float) -> None:
        if self.truth is None:
            poses = {n: p for n, rt in self.agvs.items() if (p := rt.pose(now)) is not None}
        else:
            poses = {n: (p.x, p.y, p.theta) if hasattr(p, "x") else p for n, p in self.truth().items()}
        names = sorted(poses)
        footprint = self.plant.limits.footprint_mm
        for i, a in enumerate(names):
            pa = poses[a]
            for b in names[i + 1:]:
                pb = poses[b]
                d = math.hypot(pa[0] - pb[0], pa[1] - pb[1])
                if d < self.min_sep:
                    self.min_sep, self.min_sep_pair, self.min_sep_t = d, (a, b), now
                pair = (a, b)
                if d <= footprint + 0.5:  # the simulator stops two bodies at contact
                    if pair not in self._in_contact:
                        self._in_contact.add(pair)
                        self.collisions += 1
                        self.journal.write("event", now, code="COLLISION", agvs=[a, b], dist_mm=round(d, 1))
                else:
                    self._in_contact.discard(pair)
        for n, t_kill in self.killed.items():
            if self.truth is None:
                continue
            rt = self.agvs[n]
            cmd = getattr(rt, "truth_cmd", None)
            if n not in self.stop_latency and cmd is not None:
                cl, cr = cmd()
                if cl == 0.0 and cr == 0.0:
                    # link death -> the firmware has told the Create to stop (watchdog)
                    self.stop_latency[n] = now - t_kill
            speeds = getattr(rt, "truth_wheels", None)
            if n not in self.rest_latency and speeds is not None:
                wl, wr = speeds()
                if abs(wl) < 5.0 and abs(wr) < 5.0:
                    self.rest_latency[n] = now - t_kill  # ... and the wheels are at rest
        if now >= self._next_pose:
            self._next_pose = now + self.cfg.pose_sample_s
            for n, rt in self.agvs.items():
                est = rt.pose(now)
                rec: dict = {"agv": n}
                if est is not None:
                    rec.update(x=round(est[0], 1), y=round(est[1], 1), th=round(est[2], 4))
                tp = poses.get(n) if self.truth is not None else None
                if tp is not None:
                    rec.update(gx=round(tp[0], 1), gy=round(tp[1], 1), gth=round(tp[2], 4))
                    self.trajectories[n].append((now, tp[0], tp[1]))
                    if est is not None:
                        self.pose_errors.append((now, n, math.hypot(est[0] - tp[0], est[1] - tp[1])))
                elif est is not None:
                    self.trajectories[n].append((now, est[0], est[1]))
                if "x" not in rec and "gx" not in rec:
                    continue
                if "x" not in rec:
                    rec.update(x=rec["gx"], y=rec["gy"], th=rec["gth"])
                rec["docked"] = rt.docked_at
                if rt.battery_pct is not None:
                    rec["battery"] = round(rt.battery_pct, 2)
                self.journal.write("pose", now, **rec)
