"""Battery planning for the scheduler: estimated drain per task and planned exchanges.

An exchange happens where an AGV is below `exchange_below_pct` at the end of a job (at
storage, vessel put back) and its row of the schedule (its *role*) still has work:
* **swap** (Garza et al., Advanced AGV Drive Control in a Pipeless Plant, group project report, TU
  Dortmund, April 2015, chapter 6) — when an unused spare AGV with charge is available:
  the spare leaves its place (typically docked at a charger), drives to storage and takes
  over the role's remaining jobs; the low AGV drives to a free charger and stays docked
  there, charging. The role loses no time beyond the storage hand-over;
* **trip** — with no spare left: the low AGV drives to a free charger, is exchanged there
  (`exchange_s`) and returns to its park place before its next job.
The scheduler re-solves with the exchanges as fixed constraints (see schedule.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model.plant import Plant


@dataclass(frozen=True)
class Exchange:
    job: int               # after this job's drop-off
    role: str              # the schedule row (selected AGV name) whose jobs continue
    low: str               # the physical AGV that is low
    charger: str           # where the low AGV goes
    spare: str | None      # the AGV that takes over (swap), None for a trip


def start_place(plant: Plant, agv: str) -> str:
    """Where an AGV is at time 0: the station it starts docked at, or its start pose."""
    return plant.agv(agv).start_docked or f"start:{agv}"


def physical_agv(order: list[int], exchanges: list[Exchange], role: str) -> dict[int, str]:
    """Which physical AGV does each of the role's jobs (`order`: the role's jobs in order)."""
    swaps = {e.job: e.spare for e in exchanges if e.role == role and e.spare}
    out, who = {}, role
    for j in order:
        out[j] = who
        if j in swaps:
            who = swaps[j]
    return out


def free_charger(plant: Plant, names: list[str], exchanges: list[Exchange]) -> str | None:
    """A charger nobody holds: not the start dock of an AGV outside the selection (a spare
    waits there, or did until it swapped in) and not one a swapped-out AGV now charges at."""
    held = {a.start_docked for a in plant.agvs if a.start_docked and a.name not in names}
    held |= {e.charger for e in exchanges if e.spare}
    free = [s.name for s in plant.of_type("charging") if s.name not in held]
    return free[0] if free else None


def free_spare(plant: Plant, names: list[str], exchanges: list[Exchange]) -> str | None:
    """The first spare AGV (plant order) outside the selection, not yet swapped in, whose
    charge is above the threshold."""
    used = {e.spare for e in exchanges if e.spare}
    for a in plant.agvs:
        if a.spare and a.movable and a.name not in names and a.name not in used and a.battery_pct > plant.exchange_below_pct:
            return a.name
    return None


def battery_profile(sched, plant: Plant) -> dict[str, list[tuple[float, float]]]:
    """Estimated charge (%) of each AGV after each of its tasks: moving (travel, dock and
    undock) draws battery_moving_ma, everything else battery_idle_ma. A spare waiting
    docked at a charger does not drain; after a trip exchange the battery is full again;
    after a swap the low AGV charges at the charger (its level is shown on arrival)."""
    out = {}
    for a in sched.agvs:
        agv = plant.agv(a)
        pct = agv.battery_pct
        on_charger = agv.start_docked in {s.name for s in plant.of_type("charging")}
        t = 0.0
        pts = [(0.0, pct)]
        for k, task in enumerate(sched.of_agv(a)):
            idle = 0.0 if (k == 0 and on_charger) else max(0.0, task.start - t)
            if task.kind == "travel":
                moving = task.end - task.start
            else:
                moving = task.detail.get("dock_s", 0) + task.detail.get("undock_s", 0)
                idle += task.end - task.start - moving
            if task.kind == "exchange" and task.detail.get("charging"):
                moving, idle = task.detail.get("dock_s", 0), 0.0  # on the charger: only docking drains
            mah = (moving * plant.battery_moving_ma + idle * plant.battery_idle_ma) / 3600.0
            pct -= 100.0 * mah / plant.battery_capacity_mah
            if task.kind == "exchange" and not task.detail.get("charging"):
                pct = 100.0
            t = task.end
            pts.append((round(task.end, 3), round(pct, 2)))
        out[a] = pts
    return out


def plan_exchanges(sched, plant: Plant, order: dict[str, list[int]], store_task: dict[int, str],
                   names: list[str], exchanges: list[Exchange]) -> list[Exchange]:
    """New exchanges: per role, the first job end where its AGV is below the threshold and
    the role still has work (`store_task`: job → id of its store task)."""
    sched.battery = battery_profile(sched, plant)
    done = {e.job for e in exchanges}
    new: list[Exchange] = []
    for role in names:
        seq = order[role]
        phys = physical_agv(seq, exchanges, role)
        for j in seq[:-1]:
            if j in done:
                continue
            who = phys[j]
            end = next(t.end for t in sched.tasks if t.id == store_task[j])
            if dict(sched.battery[who]).get(end, 100.0) >= plant.exchange_below_pct:
                continue
            taken = exchanges + new
            charger = free_charger(plant, names, taken)
            if charger is None:
                sched.warnings.append(f"{who} is below {plant.exchange_below_pct:g} % after {store_task[j]} "
                                      "but no charging station is free for an exchange")
                break
            new.append(Exchange(j, role, who, charger, free_spare(plant, names, taken)))
            break
    if new and len(exchanges) + len(new) > 3 * len(names):
        sched.warnings.append("too many battery exchanges; check battery.* in the plant file")
        return []
    return new
