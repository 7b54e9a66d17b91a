"""What every AGV is doing, as the run's time budget counts it (time_budget.py), journaled
as an ACTIVITY event whenever it changes.

Activities:
  driving             a planned move under way (also while it slows down for a hold)
  docking             firmware docking or undocking
  station             a station operation (pick-up, filling, mixing, drop-off)
  waiting_station     ready, but the station is still another AGV's (the plan's station order),
                      or storage has no free slot
  waiting_agv         held by the dependency graph: another AGV must get past first (standing
                      at a hold point, or before the move starts), or the others must stand
                      still for a move alone
  waiting_hardening   ready to pick up a layer whose previous layer has not hardened yet
  waiting_battery     its own battery exchange, or the plant paused for another's
  idle                nothing to do (before its first task, after its last, a spare), or
                      held for a reason outside the plan (the operator's pause, no pose)
The event's `on` names the AGV waited for, where there is one (the critical path follows it).
"""

from __future__ import annotations

ACTIVITIES = ("driving", "docking", "station", "waiting_station", "waiting_agv", "waiting_hardening",
              "waiting_battery", "idle")
STILL_MM_S = 5.0  # wheels slower than this on a held move: it stands at its hold point


def _station_taken(ex, action) -> bool:
    """The plan's station order still holds `action` back (an AGV before it there)."""
    for role, idx in getattr(action, "after", ()) or ():
        other = ex.agents.get(role)
        if other is not None and other.actions[idx].state != "done":
            return True
    return False


def _next_dock(agent, a):
    nxt = agent.actions[a.index + 1] if a.index + 1 < len(agent.actions) else None
    return nxt if nxt is not None and nxt.kind == "dock" and nxt.station == a.station else None


def _phys_of(ex, role: str | None) -> str | None:
    other = ex.agents.get(role) if role else None
    return other.phys.name if other is not None else None


def classify(ex, agent) -> tuple[str, str | None]:
    """(activity, AGV waited for or None) of one role's AGV now."""
    exchange = getattr(ex, "exchange", None)
    if exchange is not None and (exchange.agent is agent
                                 or agent.phys.name in (exchange.low.name, exchange.spare.name)):
        return "waiting_battery", None  # the low AGV and its spare, whichever role each plays
    a = agent.current
    if a is None:
        return "idle", None
    battery_pause = ex.paused_by is not None and ex.paused_by != agent.role
    if a.state == "running":
        if a.kind in ("dock", "undock"):
            return "docking", None
        if a.kind == "op":
            return "station", None
        lim = agent.phys.limiter
        still = max(abs(lim.left), abs(lim.right)) < STILL_MM_S
        if a.kind != "move" or not (agent.held and still):
            return "driving", None
        if battery_pause:
            return "waiting_battery", None
        if ex.operator_hold:
            return "idle", None
        nxt = _next_dock(agent, a)
        if nxt is not None and _station_taken(ex, nxt):
            return "waiting_station", _phys_of(ex, next((r for r, i in nxt.after
                                                         if ex.agents[r].actions[i].state != "done"), None))
        return "waiting_agv", _phys_of(ex, agent.blocked_by)
    # pending: why_waiting said why (agent.waiting_for) this control step
    why = agent.waiting_for or ""
    if not why:
        return "idle", None  # starts this very step
    if battery_pause:
        return "waiting_battery", None
    if ex.operator_hold:
        return "idle", None
    if _station_taken(ex, a) or "free storage slot" in why:
        return "waiting_station", _phys_of(ex, agent.blocked_by)
    if "hardening" in why or "back in storage" in why:
        return "waiting_hardening", None
    if agent.blocked_by is not None or "stand still" in why or "move alone" in why:
        return "waiting_agv", _phys_of(ex, agent.blocked_by)
    return "idle", None


class ActivityLog:
    """Journals each AGV's activity when it changes (one ACTIVITY event per change)."""

    def __init__(self, journal) -> None:
        self.journal = journal
        self.last: dict[str, tuple] = {}

    def note(self, ex, now: float) -> None:
        seen = set()
        for agent in ex.agents.values():
            name = agent.phys.name
            if name in seen:
                continue
            seen.add(name)
            self._write(name, agent.role, classify(ex, agent), now)
        exchange = getattr(ex, "exchange", None)
        for name in ex.agvs:
            if name in seen:
                continue
            busy = exchange is not None and name in (exchange.low.name, exchange.spare.name)
            self._write(name, None, ("waiting_battery" if busy else "idle", None), now)

    def _write(self, name: str, role: str | None, what: tuple, now: float) -> None:
        if self.last.get(name) == what:
            return
        self.last[name] = what
        self.journal.write("event", now, agv=name, code="ACTIVITY", activity=what[0], role=role, on=what[1])
