"""A Plan turned into what the executor runs: per AGV (role) an ordered list of actions.

Actions are the route's legs (move / dock / undock) and the schedule's station tasks
(pickup / fill / mix / store) in between, placed after the dock leg that brings the AGV to
the task's station. Conditions other than "the previous action of this AGV is done":

* leg dependencies from the router (this AGV must not leave waypoint j of its leg until
  AGV b has reached waypoint k of its leg m) — the action dependency graph;
* station exclusivity, from the schedule's order of tasks at each station: an AGV docks
  only after the AGV before it at that station has undocked (a safety net; the router's
  graph normally implies it);
* hardening: a layer's pickup waits until the previous layer of that piece has been back in
  storage for the plant's hardening time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..control.trajectory import TimedPath

STATION_TASKS = ("pickup", "fill", "mix", "store", "exchange")


class PlanError(ValueError):
    """The plan cannot be executed as given (names the AGV, leg or task)."""


@dataclass
class Dep:
    waypoint: int      # this leg's waypoint that must not be left before ...
    agv: str           # ... that AGV (role) ...
    leg: int           # ... has reached, on its leg with this index, ...
    reached: int       # ... this waypoint.


@dataclass
class Action:
    kind: str                  # move | dock | undock | op
    role: str
    index: int = 0             # position in the role's list
    leg_index: int | None = None
    station: str | None = None
    task: Any = None           # schedule Task for ops (and the leg's task id for legs)
    op: str | None = None      # pickup | fill | mix | store | exchange
    piece: str | None = None
    layer: int | None = None
    path: TimedPath | None = None
    waypoint_s: list[float] = field(default_factory=list)  # arc length of each waypoint
    waypoint_t: list[float] = field(default_factory=list)  # plan time of each waypoint (rel.)
    deps: list[Dep] = field(default_factory=list)
    exclusive: bool = False    # the router found no safe timing for it: run it alone
    after: list[tuple[str, int]] = field(default_factory=list)  # (role, action index) done first
    planned_start: float = 0.0
    planned_end: float = 0.0
    # runtime
    state: str = "pending"     # pending | running | done | failed | skipped
    started_at: float | None = None
    ended_at: float | None = None

    @property
    def label(self) -> str:
        if self.kind == "op":
            return f"{self.op} {self.piece} layer {self.layer + 1} at {self.station}"  # layers as people count
        if self.kind == "move":
            return f"move → {self.station or 'park'}"
        return f"{self.kind} {self.station}"

    @property
    def task_id(self) -> str | None:
        t = self.task
        return getattr(t, "id", t if isinstance(t, str) else None)


def completes_layer(task) -> bool:
    """A store finishes its layer, except a resumed run's putting back of a vessel that was
    not mixed yet (planning/start_state.py): that layer is done again from storage."""
    return bool((_get(task, "detail") or {}).get("completes_layer", True))


def _get(obj, name, default=None):
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _path_from_waypoints(wps: list) -> tuple[TimedPath, list[float], list[float]]:
    t0 = float(wps[0][3])
    samples = [(float(w[3]) - t0, float(w[0]), float(w[1]), float(w[2])) for w in wps]
    path = TimedPath(samples)
    # Arc length and relative time per original waypoint index (TimedPath may merge samples).
    s_list, t_list, s = [], [], 0.0
    prev = None
    for w in wps:
        if prev is not None:
            s += ((w[0] - prev[0]) ** 2 + (w[1] - prev[1]) ** 2) ** 0.5
        s_list.append(s)
        t_list.append(float(w[3]) - t0)
        prev = w
    return path, s_list, t_list


def build_actions(plan: Any, hardening_s: float) -> dict[str, list[Action]]:
    """Per role (planned AGV name) its ordered actions; raises PlanError if inconsistent."""
    schedule = _get(plan, "schedule")
    routes = _get(plan, "routes")
    agv_routes = _get(routes, "agvs") or {}
    tasks = list(_get(schedule, "tasks") or [])
    out: dict[str, list[Action]] = {}
    for role, route in agv_routes.items():
        items: list[tuple[float, int, Action]] = []
        for leg in sorted(_get(route, "legs") or [], key=lambda lg: _get(lg, "index")):
            kind = _get(leg, "kind")
            wps = _get(leg, "waypoints") or []
            if kind not in ("move", "dock", "undock"):
                raise PlanError(f"AGV {role}: leg {_get(leg, 'index')} has unknown kind {kind!r}")
            if not wps:
                raise PlanError(f"AGV {role}: leg {_get(leg, 'index')} ({kind}) has no waypoints")
            a = Action(kind, role, leg_index=int(_get(leg, "index")), station=_get(leg, "station"),
                       task=_get(leg, "task"), planned_start=float(wps[0][3]), planned_end=float(wps[-1][3]))
            if kind == "move":
                a.path, a.waypoint_s, a.waypoint_t = _path_from_waypoints(wps)
            else:
                a.waypoint_s = [0.0] * len(wps)
                a.waypoint_t = [float(w[3]) - float(wps[0][3]) for w in wps]
            for d in _get(leg, "deps") or []:
                # The firmware docks and undocks in one motion that cannot be held part-way,
                # so a gate inside a dock or undock leg gates its start.
                gate = int(_get(d, "waypoint")) if kind == "move" else 0
                a.deps.append(Dep(gate, str(_get(d, "agv")), int(_get(d, "leg")), int(_get(d, "reached"))))
            items.append((a.planned_start, 0, a))
        for task in tasks:
            kind = _get(task, "kind")
            if _get(task, "agv") != role or kind not in STATION_TASKS:
                continue
            detail = _get(task, "detail") or {}
            t_op = float(_get(task, "start")) + float(detail.get("dock_s", 0.0))
            a = Action("op", role, station=_get(task, "station"), task=task, op=kind,
                       piece=_get(task, "piece"), layer=_get(task, "layer"),
                       planned_start=t_op,
                       planned_end=float(_get(task, "end")) - float(detail.get("undock_s", 0.0)))
            items.append((t_op, 1, a))
        items.sort(key=lambda it: (it[0], it[1]))
        actions = [it[2] for it in items]
        docked = None
        for i, a in enumerate(actions):
            a.index = i
            if a.kind == "dock":
                docked = a.station
            elif a.kind == "undock":
                docked = None
            elif a.kind == "op" and docked != a.station and not (
                    i == 0 and (_get(a.task, "detail") or {}).get("docked_at_start")):
                raise PlanError(f"AGV {role}: task {a.task_id} ({a.op} at {a.station}) is not "
                                f"preceded by docking at {a.station} in its route")
        out[role] = actions
    failed = " ".join(str(f) for f in (_get(routes, "failures") or []))
    for acts in out.values():
        for a in acts:
            if a.kind == "move" and a.task_id and f" {a.task_id}:" in f" {failed}":
                a.exclusive = True
    _station_order(out, tasks)
    _hardening(out)
    return out


def _station_order(out: dict[str, list[Action]], tasks: list) -> None:
    """Dock at a station only after the previous AGV there has undocked."""
    ops = [a for acts in out.values() for a in acts if a.kind == "op"]
    by_station: dict[str, list[Action]] = {}
    for a in ops:
        by_station.setdefault(a.station, []).append(a)
    for station, lst in by_station.items():
        lst.sort(key=lambda a: a.planned_start)
        for prev, nxt in zip(lst, lst[1:]):
            if prev.role == nxt.role:
                continue
            acts_prev, acts_next = out[prev.role], out[nxt.role]
            undock = next((b for b in acts_prev[prev.index + 1:] if b.kind == "undock"), None)
            dock = next((b for b in reversed(acts_next[:nxt.index]) if b.kind == "dock"), None)
            if undock is not None and dock is not None:
                dock.after.append((prev.role, undock.index))


def _hardening(out: dict[str, list[Action]]) -> None:
    """Pickup of layer L waits for the store of layer L-1 of the same piece (timer in executor)."""
    stores = {(a.piece, a.layer): a for acts in out.values() for a in acts
              if a.kind == "op" and a.op == "store" and completes_layer(a.task)}
    for acts in out.values():
        for a in acts:
            if a.kind == "op" and a.op == "pickup" and a.layer:
                prev = stores.get((a.piece, a.layer - 1))
                if prev is not None and prev.role != a.role:
                    a.after.append((prev.role, prev.index))
