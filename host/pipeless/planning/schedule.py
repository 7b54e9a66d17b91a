"""The scheduler: the plant as a flexible job shop with transport, solved with CP-SAT.

Model (all times in whole steps of SDT = 1 s; the route grid travel.DT divides it):
* one *job* per layer: storage pick-up → filling at one station, or at both in either order
  (an order literal) → mixing → storage drop-off → hardening (no station, no AGV);
  layers of a piece run in order, the next one after the previous has hardened;
* each job is done by one AGV (a circuit per AGV over the jobs it takes, self-loops for
  jobs it does not take); the AGV stays with its vessel for the whole job; between two
  jobs it either goes to its park pose and back, or *stays docked at storage* (a literal
  on the arc), which makes the next pick-up the faster `pickup_docked` one;
* a station visit spans arrival at the approach pose → docking → operation (plus any
  waiting, the AGV blocks the station) → undocking, plus `clear_s` for the AGV to get out
  of the way; visits at one station never overlap (no-overlap per station);
* a transit takes exactly its window (travel.TravelModel), so waiting happens docked;
* storage capacity bounds the pieces in progress (cumulative);
* battery: after solving, each AGV's charge is estimated along its timeline; where it is
  below `exchange_below_pct` at the end of a job (at storage, no vessel aboard) and the
  AGV has more work, an exchange (to a charger and back) is added and the model re-solved.
Warm start: a dispatching heuristic (jobs by layer then piece, each to the AGV that is free
first) gives the assignment and sequence as solution hints.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

from ortools.sat.python import cp_model

from .plant import Plant
from .recipe import Recipe
from .roadmap import park_place
from .travel import DT, TravelModel, dock_s, param

SDT = 1.0  # the scheduler's time unit, s (coarser than the route grid: smaller domains)
_PER = int(round(SDT / DT))


def ticks(seconds: float) -> int:
    """Seconds → whole scheduler steps, rounded up."""
    return int(math.ceil(seconds / SDT - 1e-9))


def _windows(tm: TravelModel):
    """Transit windows in scheduler steps (the router's windows, rounded up)."""
    return lambda a, b: -(-tm.window(a, b) // _PER)


class ScheduleError(RuntimeError):
    pass


@dataclass
class Task:
    id: str
    piece: str | None
    layer: int | None
    kind: str  # pickup | fill | mix | store | harden | exchange | travel
    station: str | None
    agv: str | None
    start: float
    end: float
    detail: dict = field(default_factory=dict)


@dataclass
class Schedule:
    tasks: list[Task]
    makespan: float
    lower_bound: float
    gap: float
    proven_optimal: bool
    status: str
    solve_s: float
    agvs: list[str]
    battery: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def of_agv(self, agv: str) -> list[Task]:
        return sorted((t for t in self.tasks if t.agv == agv), key=lambda t: (t.start, t.end))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["tasks"] = [asdict(t) for t in self.tasks]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Schedule":
        d = dict(d)
        d["tasks"] = [Task(**t) for t in d["tasks"]]
        d["battery"] = {k: [tuple(x) for x in v] for k, v in d.get("battery", {}).items()}
        return cls(**d)


@dataclass
class _Job:
    idx: int
    piece: str
    layer: int
    fills: list[tuple[str, float, float]]  # (station, op seconds, ml)


def select_agvs(plant: Plant, agvs) -> list[str]:
    if agvs is None:
        names = [a.name for a in plant.agvs if not a.spare] or [a.name for a in plant.agvs]
    elif isinstance(agvs, int):
        if not 1 <= agvs <= len(plant.agvs):
            raise ScheduleError(f"plant {plant.name!r} has {len(plant.agvs)} AGVs, cannot use {agvs}")
        ordered = [a for a in plant.agvs if not a.spare] + [a for a in plant.agvs if a.spare]
        names = [a.name for a in ordered[:agvs]]
    else:
        names = list(agvs)
        for n in names:
            plant.agv(n)  # KeyError names the unknown AGV
    return names


def _jobs(recipe: Recipe, plant: Plant) -> list[_Job]:
    fillers = plant.of_type("filling")
    jobs = []
    for piece in recipe.pieces:
        for li, layer in enumerate(piece.layers):
            per_station: dict[str, float] = {}
            for colour, ml in layer.colours.items():
                st = next((s for s in fillers if colour in s.colours), None)
                if st is None:
                    raise ScheduleError(f"colour {colour!r} of piece {piece.name!r} layer {li + 1} is offered by no filling station")
                per_station[st.name] = per_station.get(st.name, 0.0) + ml
            fills = []
            for name, ml in per_station.items():
                t = plant.stations[name].times
                fills.append((name, t.get("settle", 0.0) + t.get("per_100ml", 10.0) * ml / 100.0, ml))
            jobs.append(_Job(len(jobs), piece.name, li, fills))
    return jobs


# Outer wall-clock cap, as a multiple of the deterministic budget (see _model).
WALL_CAP_FACTOR = 4.0


def schedule(recipe: Recipe, plant: Plant, time_limit_s: float = 10.0, agvs=None,
             workers: int = 2, log: bool = False, seed: int = 0) -> Schedule:
    """Solve the recipe on the plant; see the module docstring for the model."""
    recipe.check_colours(plant)
    names = select_agvs(plant, agvs)
    tm = TravelModel(plant)
    jobs = _jobs(recipe, plant)
    if not jobs:
        raise ScheduleError("the recipe has no layers")
    exchanges: list[tuple[int, str]] = []
    t0 = time.perf_counter()
    hint = None
    for _round in range(4):
        # Each round gets the same deterministic budget (ARCHITECTURE rule 4: the result
        # must not depend on how fast the machine is); wall time is only a safety cap.
        sol = _solve(jobs, plant, names, tm, time_limit_s, exchanges, hint, workers, log, seed)
        sched = _extract(sol, jobs, plant, names, tm, exchanges)
        new = _plan_exchanges(sched, plant, sol, exchanges)
        if not new:
            break
        exchanges += new
        hint = sol
    sched.solve_s = time.perf_counter() - t0
    return sched


@dataclass
class _Sol:
    status: str
    makespan: int
    bound: int
    values: dict
    order: dict  # agv -> [job idx]
    raw: list = field(default_factory=list)  # every model variable, for a full hint


def _solve(jobs, plant, names, tm, time_limit_s, exchanges, hint, workers, log, seed=0) -> _Sol:
    """Warm start: the dispatching heuristic's assignment and order (or the previous
    round's) are turned into a complete feasible schedule by list scheduling, which is
    given to CP-SAT as its hint and kept if the solver finds nothing better in time."""
    cap = plant.of_type("storage")[0].capacity or len(jobs)
    seq = hint.order if hint else _dispatch(jobs, names, cap)
    greedy = _greedy(jobs, plant, names, tm, seq, exchanges, cap)
    full = _model(jobs, plant, names, tm, time_limit_s, exchanges, None, greedy, workers, log, seed)
    if full.values and (greedy is None or full.makespan <= greedy.makespan):
        return full
    if greedy is not None:
        greedy.bound = full.bound  # the full model's bound is valid for any schedule
        greedy.status = "FEASIBLE"
        return greedy
    raise ScheduleError(f"no schedule found within {time_limit_s:.1f} s (solver status {full.status}); "
                        "give more --time-limit")


def _greedy(jobs, plant, names, tm, seq, exchanges, cap) -> "_Sol | None":
    """List scheduling with blocking: each AGV does its jobs in `seq` order; a job starts
    as early as its AGV, its piece (hardened) and the storage capacity allow; at every
    visit the AGV waits docked until the next station is free."""
    storage = plant.of_type("storage")[0].name
    mixer = plant.of_type("mixing")[0].name
    st_t = plant.stations[storage].times
    H = ticks(plant.hardening_s)
    clear = ticks(param(plant, "clear_s"))
    d = {x: ticks(dock_s(plant, x)) for x in plant.stations}
    W = _windows(tm)
    pick, drop = ticks(st_t["pickup"]), ticks(st_t["dropoff"])
    mix_op = ticks(sum(plant.stations[mixer].times.values()))
    stagger = _stagger(plant, names)
    exch_after = dict(exchanges)
    avail, home, first = {}, {}, {}
    for a in names:
        init, to_st, home[a] = _home_legs(plant, a, storage, d, W, stagger)
        first[a] = init + to_st
        avail[a] = None
    free = {x: 0 for x in plant.stations}
    ready: dict[str, int] = {}
    in_progress: dict[str, int | None] = {}  # piece -> end (None while unknown)
    last_layer = {}
    for j in jobs:
        last_layer[j.piece] = max(last_layer.get(j.piece, 0), j.layer)
    vals, order = {}, {a: [] for a in names}
    todo = {a: list(js) for a, js in seq.items()}
    makespan = 0
    while any(todo.values()):
        best = None
        for a in names:
            if not todo[a]:
                continue
            job = jobs[todo[a][0]]
            t = first[a] if avail[a] is None else avail[a]
            t = max(t, ready.get(job.piece, 0))
            if job.layer == 0:
                busy = [e for p_, e in in_progress.items() if e is None or e > t]
                if len(busy) >= cap:
                    ends = sorted(e for e in busy if e is not None)
                    if len(busy) - len(ends) >= cap or not ends:
                        continue
                    t = max(t, ends[len(busy) - cap])
            if best is None or t < best[0]:
                best = (t, a)
        if best is None:
            return None  # the given order cannot be completed
        t, a = best
        j = todo[a].pop(0)
        job = jobs[j]
        if job.layer == 0:
            in_progress[job.piece] = None
        visits = [("P", storage, 2 * d[storage] + pick)]
        visits += [(f"F{k}", f, 2 * d[f] + ticks(op)) for k, (f, op, _) in enumerate(job.fills)]
        visits += [("M", mixer, 2 * d[mixer] + mix_op), ("D", storage, 2 * d[storage] + drop)]
        arr = max(t, free[storage])
        for n, (key, st, dur) in enumerate(visits):
            leave = arr + dur
            if n + 1 < len(visits):
                nxt = visits[n + 1][1]
                w = W(st, nxt)
                if nxt != st:
                    leave = max(leave, free[nxt] - w)
            vals[(j, key)] = (arr, leave)
            free[st] = leave + clear
            if n + 1 < len(visits):
                arr = leave + W(st, visits[n + 1][1])
        aD, lD = vals[(j, "D")]
        h = aD + d[storage] + drop
        vals[("h", j)], vals[("stay_in", j)], vals[("stay_out", j)], vals[("order", j)] = h, 0, 0, 1
        ready[job.piece] = h + H
        if job.layer == last_layer[job.piece]:
            in_progress[job.piece] = h + H
        makespan = max(makespan, h + H)
        extra = home[a]
        if j in exch_after:
            ch = exchange_charger(plant, names)
            pk = park_place(plant, plant.agv(a))
            extra = (W(storage, ch) + 2 * d[ch] + ticks(param(plant, "exchange_s")) + W(ch, pk)
                     + (2 * d[pk] if pk in plant.stations else 0) + W(pk, storage))
        avail[a] = lD + extra
        order[a].append(j)
    return _Sol("GREEDY", makespan, 0, vals, order)


def _model(jobs, plant, names, tm, time_limit_s, exchanges, fix, full_hint, workers, log, seed=0) -> _Sol:
    storage = plant.of_type("storage")[0].name
    mixer = plant.of_type("mixing")[0].name
    st_t = plant.stations[storage].times
    mix_op = sum(plant.stations[mixer].times.values())
    H = ticks(plant.hardening_s)
    clear = ticks(param(plant, "clear_s"))
    d = {s: ticks(dock_s(plant, s)) for s in plant.stations}
    pick, pick_docked, drop = ticks(st_t["pickup"]), ticks(st_t.get("pickup_docked", st_t["pickup"])), ticks(st_t["dropoff"])
    W = _windows(tm)
    n = len(jobs)
    m = cp_model.CpModel()

    # Horizon: everything one after the other.
    per_job = 2 * (d[storage] * 2 + pick + drop) + sum(2 * d[f] + ticks(op) for j in jobs for f, op, _ in j.fills) // max(1, n) \
        + 2 * d[mixer] + ticks(mix_op) + 4 * max(W(storage, mixer), 1) + 4 * max((W(storage, park_place(plant, plant.agv(a))) for a in names), default=0) + H
    # Generous: every job alone, one after the other, with every hand-over margin.
    horizon = (per_job + 6 * clear) * n + 10 * ticks(param(plant, "exchange_s")) + 1000
    NV = lambda nm: m.NewIntVar(0, horizon, nm)  # noqa: E731

    station_ivs: dict[str, list] = {s: [] for s in plant.stations}
    V = {}  # (job, name) -> (arrive, leave)
    stay_in = {j.idx: m.NewBoolVar(f"stay_in{j.idx}") for j in jobs}
    stay_out = {j.idx: m.NewBoolVar(f"stay_out{j.idx}") for j in jobs}
    order = {}
    harden = {}
    busy_ivs = []
    busy = {}
    min_busies = []

    def iv(a, e, nm):
        sz = NV(f"sz_{nm}")
        m.Add(sz == e - a)
        return m.NewIntervalVar(a, sz, e, nm)

    def visit(j, key, station, min_size_expr, end_extra):
        a, l, e = NV(f"a{j}{key}"), NV(f"l{j}{key}"), NV(f"e{j}{key}")
        m.Add(l - a >= min_size_expr)
        m.Add(e == l + end_extra)
        station_ivs[station].append(iv(a, e, f"iv{j}{key}"))
        V[(j, key)] = (a, l)
        return a, l

    for job in jobs:
        j = job.idx
        aP, lP = visit(j, "P", storage, (d[storage] + pick + d[storage]) - (d[storage] + pick - pick_docked) * stay_in[j], clear)
        fills = []
        for k, (f, op, _) in enumerate(job.fills):
            fills.append((f,) + visit(j, f"F{k}", f, 2 * d[f] + ticks(op), clear))
        aM, lM = visit(j, "M", mixer, 2 * d[mixer] + ticks(mix_op), clear)
        aD, lD = visit(j, "D", storage, d[storage] + drop + d[storage] - d[storage] * stay_out[j], clear - clear * stay_out[j])
        if len(fills) == 1:
            f, aF, lF = fills[0]
            m.Add(aF == lP + W(storage, f))
            m.Add(aM == lF + W(f, mixer))
        else:
            (f1, a1, l1), (f2, a2, l2) = fills
            o = m.NewBoolVar(f"o{j}")
            order[j] = o
            m.Add(a1 == lP + W(storage, f1)).OnlyEnforceIf(o)
            m.Add(a2 == l1 + W(f1, f2)).OnlyEnforceIf(o)
            m.Add(aM == l2 + W(f2, mixer)).OnlyEnforceIf(o)
            m.Add(a2 == lP + W(storage, f2)).OnlyEnforceIf(o.Not())
            m.Add(a1 == l2 + W(f2, f1)).OnlyEnforceIf(o.Not())
            m.Add(aM == l1 + W(f1, mixer)).OnlyEnforceIf(o.Not())
        m.Add(aD == lM + W(mixer, storage))
        h = NV(f"h{j}")
        m.Add(h == aD + d[storage] + drop)
        harden[j] = h
        # The AGV is busy with the job from pick-up arrival to drop-off departure; its
        # shortest possible length (fastest fill order, docked pick-up, staying docked)
        # makes the per-AGV no-overlap below give a real bound.
        if len(job.fills) == 1:
            f = job.fills[0][0]
            legs = W(storage, f) + W(f, mixer)
        else:
            (f1, _, _), (f2, _, _) = job.fills
            legs = min(W(storage, f1) + W(f1, f2) + W(f2, mixer), W(storage, f2) + W(f2, f1) + W(f1, mixer))
        min_busy = (pick_docked + d[storage]) + legs + sum(2 * d[f] + ticks(op) for f, op, _ in job.fills) \
            + 2 * d[mixer] + ticks(mix_op) + W(mixer, storage) + d[storage] + drop
        min_busies.append(min_busy)
        bsz = NV(f"bsz{j}")
        m.Add(bsz == lD - aP)
        m.Add(bsz >= min_busy)
        busy[j] = (aP, bsz, lD)
        busy_ivs.append(m.NewIntervalVar(aP, bsz, lD, f"busy{j}"))

    for s, ivs in station_ivs.items():
        if len(ivs) > 1:
            m.AddNoOverlap(ivs)
    # Layers in order; storage capacity over pieces in progress.
    makespan = NV("makespan")
    pieces: dict[str, list[_Job]] = {}
    for job in jobs:
        pieces.setdefault(job.piece, []).append(job)
    piece_ivs = []
    for pj in pieces.values():
        for a, b in zip(pj, pj[1:]):
            m.Add(V[(b.idx, "P")][0] >= harden[a.idx] + H)
        first, last = V[(pj[0].idx, "P")][0], harden[pj[-1].idx] + H
        m.Add(makespan >= last)
        pe = NV(f"pe{pj[0].idx}")
        m.Add(pe == last)
        piece_ivs.append(iv(first, pe, f"piece{pj[0].idx}"))
    cap = plant.of_type("storage")[0].capacity or len(pieces)
    if len(pieces) > cap:
        m.AddCumulative(piece_ivs, [1] * len(piece_ivs), cap)
    # Redundant: at most |AGVs| jobs in progress at once (strengthens the bound).
    m.AddCumulative(busy_ivs, [1] * n, len(names))

    exch_after = {i: a for i, a in exchanges}
    exch_extra = {}
    for i, a in exchanges:
        ch = exchange_charger(plant, names)
        pk = park_place(plant, plant.agv(a))
        exch_extra[i] = (W(storage, ch) + 2 * d[ch] + ticks(param(plant, "exchange_s")) + W(ch, pk)
                         + (2 * d[pk] if pk in plant.stations else 0) + W(pk, storage))
        m.Add(stay_out[i] == 0)

    stagger = _stagger(plant, names)
    arcs_all = {}
    stay_lits_in = {j.idx: [] for j in jobs}
    stay_lits_out = {j.idx: [] for j in jobs}
    x = {}
    for a in names:
        init, to_st, home = _home_legs(plant, a, storage, d, W, stagger)
        arcs = []
        unused = m.NewBoolVar(f"unused_{a}")
        arcs.append((0, 0, unused))
        for job in jobs:
            j = job.idx
            xa = m.NewBoolVar(f"x{j}_{a}")
            x[(j, a)] = xa
            arcs.append((j + 1, j + 1, xa.Not()))
            f = m.NewBoolVar(f"first{j}_{a}")
            arcs.append((0, j + 1, f))
            m.Add(V[(j, "P")][0] >= init + to_st).OnlyEnforceIf(f)
            arcs.append((j + 1, 0, m.NewBoolVar(f"last{j}_{a}")))
            if j in exch_after and exch_after[j] != a:
                m.Add(xa == 0)
        for ji in jobs:
            for jk in jobs:
                i, k = ji.idx, jk.idx
                if i == k or (ji.piece == jk.piece and ji.layer > jk.layer):
                    continue
                lit = m.NewBoolVar(f"arc{i}_{k}_{a}")
                arcs.append((i + 1, k + 1, lit))
                arcs_all[(a, i, k)] = lit
                lD, aP = V[(i, "D")][1], V[(k, "P")][0]
                if i in exch_after:
                    m.Add(aP >= lD + exch_extra[i]).OnlyEnforceIf(lit)
                    continue
                s = m.NewBoolVar(f"stay{i}_{k}_{a}")
                m.AddImplication(s, lit)
                stay_lits_in[k].append(s)
                stay_lits_out[i].append(s)
                m.Add(aP == lD).OnlyEnforceIf(s)
                m.Add(aP >= lD + home).OnlyEnforceIf([lit, s.Not()])
        m.AddCircuit(arcs)
    # A bound of our own: the AGV that finishes last did at least its share of all the
    # busy time, after its start-up, and its last layer still has to harden.
    inits = []
    for a in names:
        agv = plant.agv(a)
        pk = park_place(plant, agv)
        start = agv.start_docked or f"start:{a}"
        i0 = W(pk, storage) + (d[pk] if pk in plant.stations else 0)
        if start != pk:
            i0 += stagger[a] + (d[start] if start in plant.stations else 0) + W(start, pk) + (d[pk] if pk in plant.stations else 0)
        inits.append(i0)
    total_busy = sum(min_busies)
    own_bound = min(inits) + -(-total_busy // len(names)) - d[storage] + H
    m.Add(makespan >= own_bound)
    # Alternatives: each job's busy interval is present on exactly the AGV that does it.
    for a in names:
        m.AddNoOverlap([m.NewOptionalIntervalVar(*busy[j.idx], x[(j.idx, a)], f"busy{j.idx}_{a}") for j in jobs])
    for job in jobs:
        j = job.idx
        m.AddExactlyOne(x[(j, a)] for a in names)
        m.Add(stay_in[j] == sum(stay_lits_in[j]))
        m.Add(stay_out[j] == sum(stay_lits_out[j]))
    m.Minimize(makespan)

    if fix is not None:
        for a, js in fix.items():
            for j in range(n):
                m.Add(x[(j, a)] == int(j in js))
            for i, k in zip(js, js[1:]):
                if (a, i, k) in arcs_all:
                    m.Add(arcs_all[(a, i, k)] == 1)
        for lits in stay_lits_in.values():
            for lit in lits:
                m.Add(lit == 0)
    if full_hint is not None:  # a _Sol from list scheduling
        hv = full_hint.values
        for (j, key), (a_, l_) in V.items():
            m.AddHint(a_, hv[(j, key)][0])
            m.AddHint(l_, hv[(j, key)][1])
        for j in harden:
            m.AddHint(harden[j], hv[("h", j)])
            m.AddHint(stay_in[j], 0)
            m.AddHint(stay_out[j], 0)
        for j, o in order.items():
            m.AddHint(o, hv[("order", j)])
        for a in names:
            js = full_hint.order[a]
            for j in range(n):
                m.AddHint(x[(j, a)], int(j in js))
            for i, k in zip(js, js[1:]):
                if (a, i, k) in arcs_all:
                    m.AddHint(arcs_all[(a, i, k)], 1)
        m.AddHint(makespan, full_hint.makespan)
    else:
        for o in order.values():
            m.AddHint(o, 1)

    solver = cp_model.CpSolver()
    # Deterministic search: a budget in CP-SAT's deterministic time units and interleaved
    # workers (the same subsolver batches in the same order whatever the thread timing), so
    # the same recipe, plant and seed give the same schedule in every process.  The
    # wall-clock limit is only an outer safety cap that a normal solve never reaches.
    solver.parameters.max_deterministic_time = float(time_limit_s)
    solver.parameters.max_time_in_seconds = WALL_CAP_FACTOR * float(time_limit_s) + 5.0
    solver.parameters.num_workers = workers
    solver.parameters.interleave_search = True
    solver.parameters.log_search_progress = log
    solver.parameters.random_seed = seed
    st = solver.Solve(m)
    bound = int(math.floor(solver.BestObjectiveBound() + 1e-6))
    if st not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return _Sol(solver.StatusName(st), 0, bound, {}, {})
    vals = {}
    for (j, key), (a, l) in V.items():
        vals[(j, key)] = (solver.Value(a), solver.Value(l))
    for j in harden:
        vals[("h", j)] = solver.Value(harden[j])
        vals[("stay_in", j)] = solver.Value(stay_in[j])
        vals[("stay_out", j)] = solver.Value(stay_out[j])
        vals[("order", j)] = solver.Value(order[j]) if j in order else 1
    agv_of = {j.idx: next(a for a in names if solver.Value(x[(j.idx, a)])) for j in jobs}
    seqs = {a: sorted((j for j, b in agv_of.items() if b == a), key=lambda j: vals[(j, "P")][0]) for a in names}
    sol = _Sol(solver.StatusName(st), solver.Value(makespan), bound, vals, seqs)
    sol.raw = list(solver.ResponseProto().solution)
    return sol



def _home_legs(plant: Plant, a: str, storage: str, d, W, stagger) -> tuple[int, int, int]:
    """Ticks for AGV `a`'s fixed legs, shared by the heuristic and the CP model:
    start → park place (staggered, with docking), park → storage, and a round trip
    storage → park → storage between layers."""
    pk = park_place(plant, plant.agv(a))
    start = plant.agv(a).start_docked or f"start:{a}"
    dk = d[pk] if pk in plant.stations else 0
    init = 0
    if start != pk:
        init = stagger[a] + (d[start] if start in plant.stations else 0) + W(start, pk) + dk
    return init, W(pk, storage) + dk, W(storage, pk) + 2 * dk + W(pk, storage)

def _stagger(plant: Plant, names: list[str]) -> dict[str, int]:
    """AGVs leave their start poses for their park poses one after the other, 5 s apart,
    so that the crowd at the start does not have to untangle itself all at once."""
    movers = [a for a in names if park_place(plant, plant.agv(a)) != (plant.agv(a).start_docked or f"start:{a}")]
    return {a: (movers.index(a) * ticks(5.0) if a in movers else 0) for a in names}


def _dispatch(jobs: list[_Job], names: list[str], capacity: int) -> dict[str, list[int]]:
    """List scheduling: pieces in batches that fit the storage, layer by layer within a
    batch, each job to the AGV that becomes free first."""
    free = {a: 0.0 for a in names}
    ready: dict[str, float] = {}
    out = {a: [] for a in names}
    piece_no = {}
    for j in jobs:
        piece_no.setdefault(j.piece, len(piece_no))
    for job in sorted(jobs, key=lambda j: (piece_no[j.piece] // max(1, capacity), j.layer, j.idx)):
        a = min(names, key=lambda b: max(free[b], ready.get(job.piece, 0.0)))
        start = max(free[a], ready.get(job.piece, 0.0))
        dur = 60.0 + sum(op for _, op, _ in job.fills)
        free[a] = start + dur
        ready[job.piece] = start + dur + 60.0
        out[a].append(job.idx)
    return out


def exchange_charger(plant: Plant, names: list[str]) -> str:
    chargers = [s.name for s in plant.of_type("charging")]
    if not chargers:
        raise ScheduleError("a battery exchange is needed but the plant has no charging station")
    held = {a.start_docked for a in plant.agvs if a.start_docked and a.name not in names}
    free = [c for c in chargers if c not in held]
    return (free or chargers)[0]


def _extract(sol: _Sol, jobs, plant: Plant, names, tm: TravelModel, exchanges) -> Schedule:
    storage = plant.of_type("storage")[0].name
    mixer = plant.of_type("mixing")[0].name
    st_t = plant.stations[storage].times
    H = ticks(plant.hardening_s)
    d = {s: ticks(dock_s(plant, s)) for s in plant.stations}
    W = _windows(tm)
    v = sol.values
    tasks: list[Task] = []
    S = lambda k: round(k * SDT, 3)  # noqa: E731
    exch_after = dict(exchanges)

    def station_task(tid, job, kind, station, agv, a, l, dock, op, undock, extra=None):
        det = {"dock_s": S(dock), "op_s": S(op), "undock_s": S(undock)}
        det.update(extra or {})
        tasks.append(Task(tid, job.piece if job else None, job.layer if job else None, kind, station, agv, S(a), S(l), det))

    def travel(tid, job, agv, a_place, b_place, t):
        w = W(a_place, b_place)
        tasks.append(Task(tid, job.piece if job else None, job.layer if job else None, "travel", None, agv, S(t), S(t + w),
                          {"from": a_place, "to": b_place}))
        return t + w

    for a in names:
        agv = plant.agv(a)
        pk = park_place(plant, agv)
        start = agv.start_docked or f"start:{a}"
        seq = sol.order[a]
        t = 0
        if start != pk:
            t = _stagger(plant, names)[a]
            if start in plant.stations:
                tasks.append(Task(f"{a}.undock0", None, None, "travel", None, a, S(t), S(t + d[start]), {"from": start, "to": start, "undock": True}))
                t += d[start]
            t = travel(f"{a}.to_park", None, a, start, pk, t)
        prev = None
        for j in seq:
            job = jobs[j]
            aP, lP = v[(j, "P")]
            if prev is None or not v[("stay_in", j)]:
                if pk in plant.stations:
                    und = aP - W(pk, storage) - d[pk]
                    tasks.append(Task(f"{job.piece}.L{job.layer}.leave_park", job.piece, job.layer, "travel", None, a, S(und), S(und + d[pk]),
                                      {"from": pk, "to": pk, "undock": True}))
                travel(f"{job.piece}.L{job.layer}.from_park", job, a, pk, storage, aP - W(pk, storage))
            tid = f"{job.piece}.L{job.layer}"
            if v[("stay_in", j)]:
                station_task(f"{tid}.pickup", job, "pickup", storage, a, aP, lP, 0, ticks(st_t.get("pickup_docked", st_t["pickup"])), d[storage], {"stayed_docked": True})
            else:
                station_task(f"{tid}.pickup", job, "pickup", storage, a, aP, lP, d[storage], ticks(st_t["pickup"]), d[storage])
            fills = [(f, op, ml, k) for k, (f, op, ml) in enumerate(job.fills)]
            if len(fills) == 2 and not v[("order", j)]:
                fills = fills[::-1]
            here, t = storage, lP
            for f, op, ml, k in fills:
                t = travel(f"{tid}.to_{f}", job, a, here, f, t)
                af, lf = v[(j, f"F{k}")]
                station_task(f"{tid}.fill_{f}", job, "fill", f, a, af, lf, d[f], ticks(op), d[f], {"ml": ml})
                here, t = f, lf
            travel(f"{tid}.to_mixer", job, a, here, mixer, t)
            aM, lM = v[(j, "M")]
            station_task(f"{tid}.mix", job, "mix", mixer, a, aM, lM, d[mixer], ticks(sum(plant.stations[mixer].times.values())), d[mixer])
            travel(f"{tid}.to_storage", job, a, mixer, storage, lM)
            aD, lD = v[(j, "D")]
            stays = bool(v[("stay_out", j)])
            station_task(f"{tid}.store", job, "store", storage, a, aD, lD, d[storage], ticks(st_t["dropoff"]), 0 if stays else d[storage],
                         {"stays_docked": stays})
            h = v[("h", j)]
            tasks.append(Task(f"{tid}.harden", job.piece, job.layer, "harden", None, None, S(h), S(h + H), {}))
            if not stays:
                t = lD
                if j in exch_after:
                    ch = exchange_charger(plant, names)
                    t = travel(f"{tid}.to_charger", job, a, storage, ch, t)
                    e = t + 2 * d[ch] + ticks(param(plant, "exchange_s"))
                    station_task(f"{tid}.exchange", job, "exchange", ch, a, t, e, d[ch], ticks(param(plant, "exchange_s")), d[ch])
                    t = travel(f"{tid}.charger_to_park", job, a, ch, pk, e)
                else:
                    t = travel(f"{tid}.to_park", job, a, storage, pk, t)
                if pk in plant.stations:
                    tasks.append(Task(f"{tid}.dock_park", job.piece, job.layer, "travel", None, a, S(t), S(t + d[pk]),
                                      {"from": pk, "to": pk, "dock": True}))
            prev = j
    tasks.sort(key=lambda t: (t.start, t.end, t.id))
    ms = sol.makespan
    gap = (ms - sol.bound) / ms if ms > 0 else 0.0
    sched = Schedule(tasks, S(ms), S(sol.bound), max(0.0, gap), sol.status == "OPTIMAL", sol.status, 0.0, list(names))
    return sched


def battery_profile(sched: Schedule, plant: Plant) -> dict[str, list[tuple[float, float]]]:
    """Estimated charge (%) of each AGV after each of its tasks: moving (travel, dock and
    undock) draws battery_moving_ma, everything else battery_idle_ma."""
    out = {}
    for a in sched.agvs:
        agv = plant.agv(a)
        pct = agv.battery_pct
        t = 0.0
        pts = [(0.0, pct)]
        for task in sched.of_agv(a):
            idle = max(0.0, task.start - t)
            if task.kind == "travel":
                moving = task.end - task.start
            else:
                moving = task.detail.get("dock_s", 0) + task.detail.get("undock_s", 0)
                idle += task.end - task.start - moving
            mah = (moving * plant.battery_moving_ma + idle * plant.battery_idle_ma) / 3600.0
            pct -= 100.0 * mah / plant.battery_capacity_mah
            if task.kind == "exchange":
                pct = 100.0
            t = task.end
            pts.append((round(task.end, 3), round(pct, 2)))
        out[a] = pts
    return out


def _plan_exchanges(sched: Schedule, plant: Plant, sol: _Sol, exchanges) -> list[tuple[int, str]]:
    """New exchanges: the first job end (drop-off at storage, no vessel aboard) where an
    AGV is below the threshold and still has work to do."""
    sched.battery = battery_profile(sched, plant)
    done = {i for i, _ in exchanges}
    new = []
    for a in sched.agvs:
        seq = sol.order[a]
        stores = [t for t in sched.of_agv(a) if t.kind == "store"]  # same order as seq
        level = dict(sched.battery[a])
        for j, store in list(zip(seq, stores))[:-1]:
            if j in done:
                continue
            if level.get(store.end, 100.0) < plant.exchange_below_pct:
                new.append((j, a))
                break
    if new and not plant.of_type("charging"):
        sched.warnings.append("battery below threshold but no charging station for an exchange")
        return []
    if new and len(exchanges) + len(new) > 3 * len(sched.agvs):
        sched.warnings.append("too many battery exchanges; check battery.* in the plant file")
        return []
    return new
