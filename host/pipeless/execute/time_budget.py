"""Where a run's time went: per AGV and along the critical path, the seconds in each activity
(activity.py), read from the journal's ACTIVITY events.

Per AGV: its activities partition the makespan (the executor's start to the end of the last
task), so each AGV's budget adds up to the makespan; before its first ACTIVITY event an
AGV counts as idle.

The critical path: the chain of activities that the makespan waited for, traced backwards
from the end. It starts on the AGV that finished last and walks back through its
activities; a wait for another AGV (`on`) hands the path to that AGV at the moment the wait
ended, as does a wait for hardening to the AGV that stored the layer (the hardening itself
counts as waiting_hardening). A wait whose cause is not another AGV's work (its AGV was
idle or waiting for the first one itself) stays on the path as a wait. Its budget adds up to
the makespan too.
"""

from __future__ import annotations

from .activity import ACTIVITIES

_EPS = 1e-6


def read_records(path) -> list[dict]:
    """The journal's records as plain dicts (a torn last line is left out, as on resume)."""
    import json

    out = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            try:
                out.append(json.loads(line))
            except ValueError:
                continue
    return out


def timelines(records, t0: float, t1: float) -> dict[str, list[tuple[float, float, str, str | None]]]:
    """Per AGV, [(start, end, activity, on)] covering [t0, t1] without gaps."""
    events: dict[str, list[tuple[float, str, str | None]]] = {}
    for r in records:
        if r.get("type") == "event" and r.get("code") == "ACTIVITY" and r.get("agv"):
            events.setdefault(r["agv"], []).append((float(r["t"]), r["activity"], r.get("on")))
    out = {}
    for agv, evs in events.items():
        segs = []
        t, what, on = t0, "idle", None
        for te, act, who in evs:
            te = min(max(te, t0), t1)
            if te > t + _EPS:
                segs.append((t, te, what, on))
            t = max(t, te)
            what, on = act, who
        if t1 > t + _EPS:
            segs.append((t, t1, what, on))
        out[agv] = segs
    return out


def _sum(segs) -> dict[str, float]:
    totals = {k: 0.0 for k in ACTIVITIES}
    for a, b, what, _on in segs:
        totals[what] = totals.get(what, 0.0) + (b - a)
    return totals


def _at(segs, t: float):
    """The segment in force just before t."""
    for seg in segs:
        if seg[0] < t - _EPS and t <= seg[1] + _EPS:
            return seg
    return None


def critical_path(lines: dict, records, t0: float, t1: float, max_steps: int = 10000) -> list[tuple]:
    """[(start, end, activity, agv)] from t0 to t1 (module docstring), latest first."""
    if not lines:
        return []
    stored = {}
    for r in records:
        if r.get("type") == "layer_done":
            stored[(r["piece"], int(r["layer"]))] = float(r["t"])
    pickups = [(float(r["t"]), r.get("agv"), r.get("piece"), r.get("layer")) for r in records
               if r.get("type") == "task_start" and r.get("op") == "pickup"]
    store_agv = {}
    for r in records:
        if r.get("type") == "task_end" and r.get("op") == "store" and r.get("ok"):
            store_agv[(r["piece"], int(r["layer"]))] = r.get("agv")

    def last_busy(agv):
        busy = [s for s in lines[agv] if s[2] != "idle"]
        return busy[-1][1] if busy else t0

    agv = max(lines, key=last_busy)
    t = t1
    path = []
    seen = set()  # (agv, t) the path has been at: a cycle of waits ends in a wait
    for _ in range(max_steps):
        if t <= t0 + _EPS:
            break
        seen.add((agv, t))
        seg = _at(lines[agv], t)
        if seg is None:
            path.append((t0, t, "idle", agv))
            break
        a, _b, what, on = seg
        other = on if on in lines and on != agv else None
        if what in ("waiting_agv", "waiting_station") and other is not None and (other, t) not in seen:
            oseg = _at(lines[other], t)
            if oseg is not None and oseg[2] != "idle":
                agv = other  # the path continues with what the other AGV was doing
                continue
        if what == "waiting_hardening":
            nxt = next((p for p in pickups if p[1] == agv and p[0] >= t - _EPS), None)
            key = (nxt[2], int(nxt[3]) - 1) if nxt is not None and nxt[3] else None
            if key in stored and stored[key] < t - _EPS and store_agv.get(key) in lines:
                start = max(t0, stored[key])
                path.append((start, t, "waiting_hardening", agv))
                agv, t = store_agv[key], start
                continue
        path.append((max(a, t0), t, what, agv))
        t = max(a, t0)
    return path


def time_budget(records, t0: float, t1: float) -> dict:
    """{"makespan_s", "agvs": {AGV: {activity: s}}, "critical_path": {activity: s},
    "critical_path_segments": [[start, end, activity, agv], ...] (earliest first)}."""
    lines = timelines(records, t0, t1)
    path = critical_path(lines, records, t0, t1)

    def rounded(d):
        return {k: round(v, 2) for k, v in d.items()}

    return {"makespan_s": round(t1 - t0, 2), "activities": list(ACTIVITIES),
            "agvs": {agv: rounded(_sum(segs)) for agv, segs in sorted(lines.items())},
            "critical_path": rounded(_sum(path)),
            "critical_path_segments": [[round(a - t0, 2), round(b - t0, 2), what, agv]
                                       for a, b, what, agv in reversed(path)]}
