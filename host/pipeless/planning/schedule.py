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
* battery (schedule_battery): after solving, each AGV's charge is estimated along its
  timeline; where it is below `exchange_below_pct` at the end of a job (at storage, no
  vessel aboard) and the AGV has more work, an exchange is added and the model re-solved:
  a charged spare swaps in and takes over the remaining jobs of that schedule row while
  the low AGV charges, or, with no spare left, a trip to a charger and back;
* redundant constraints for a usable gap: an analytic lower bound (schedule_bound), at
  most |AGVs| jobs in progress, and identical pieces started in recipe order.
Warm start: the best of several list schedules (_list_schedule: dynamic dispatching with
stays at storage, a few priority rules; and the older fixed-order _greedy) is given to
CP-SAT as a complete hint, and kept if the solver finds nothing better in time.
"""

from __future__ import annotations

import math
import random
import threading
import time
from dataclasses import asdict, dataclass, field

from ortools.sat.python import cp_model

from ..model.plant import Plant, plant_line
from .recipe import Recipe
from .roadmap import park_place
from .schedule_battery import Exchange, physical_agv, plan_exchanges, start_place
from .schedule_bound import StorageVisits, agv_storage_bound, station_bound
from .travel import DT, TravelModel, dock_s, param
from ..model.timebase import SCHEDULE_DT, ticks as grid_ticks

SDT = SCHEDULE_DT  # the scheduler's time unit (coarser than the route grid: smaller domains)
_PER = int(round(SDT / DT))


def ticks(seconds: float) -> int:
    """Seconds → whole scheduler steps, rounded up."""
    return grid_ticks(seconds, SDT)


def _windows(tm: TravelModel):
    """Transit windows in scheduler steps (the router's windows, rounded up)."""
    return lambda a, b: -(-tm.window(a, b) // _PER)


class ScheduleError(RuntimeError):
    pass


class StayerBlocksStation(ScheduleError):
    """An AGV that may not be moved stands docked in a lane the recipe needs: bad input (the
    plant file), found before solving."""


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
    # CP-SAT's wall-clock cap ended a search before its deterministic budget (a busy machine).
    solver_capped: bool = False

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
    """The AGVs that get work: None = every non-spare one, an int n = the first n (plant
    order, spares after the others), or a list of names. An AGV that may not be moved
    (`movable: false`) is never selected."""
    movable = [a for a in plant.agvs if a.movable]
    if agvs is None:
        names = [a.name for a in movable if not a.spare] or [a.name for a in movable]
    elif isinstance(agvs, int):
        if not 1 <= agvs <= len(movable):
            raise ScheduleError(f"plant {plant.name!r} has {len(movable)} AGV(s) that may be moved, cannot use {agvs}")
        ordered = [a for a in movable if not a.spare] + [a for a in movable if a.spare]
        names = [a.name for a in ordered[:agvs]]
    else:
        names = list(agvs)
        for n in names:
            if not plant.agv(n).movable:  # KeyError names an unknown AGV
                raise ScheduleError(f"AGV {n!r} may not be moved (movable: false in plant {plant.name!r})")
    if not names:
        raise ScheduleError(f"plant {plant.name!r} has no AGV that may be moved")
    return names


def layer_fills(plant: Plant, colours: dict[str, float], what: str = "a layer") -> list[tuple[str, float, float]]:
    """A layer's fills: per filling station its (name, operation seconds, ml), in the order
    the layer's colours first name the stations."""
    fillers = plant.of_type("filling")
    per_station: dict[str, float] = {}
    for colour, ml in colours.items():
        st = next((s for s in fillers if colour in s.colours), None)
        if st is None:
            raise ScheduleError(f"colour {colour!r} of {what} is offered by no filling station")
        per_station[st.name] = per_station.get(st.name, 0.0) + ml
    fills = []
    for name, ml in per_station.items():
        t = plant.stations[name].times
        fills.append((name, t.get("settle", 0.0) + t.get("per_100ml", 10.0) * ml / 100.0, ml))
    return fills


def _jobs(recipe: Recipe, plant: Plant) -> list[_Job]:
    jobs = []
    for piece in recipe.pieces:
        for li, layer in enumerate(piece.layers):
            fills = layer_fills(plant, layer.colours, f"piece {piece.name!r} layer {li + 1}")
            jobs.append(_Job(len(jobs), piece.name, li, fills))
    return jobs


# The warm start tries list scheduling with these priorities for pieces with work left.
# (Measured on the six-by-three example and random 6×3 instances: no single rule is best.)
LIST_TAIL_WEIGHTS = (0.0, 0.25, 0.5, 1.0, 2.0)

# The warm start's improvement loop (_improve): rounds per second of time limit, a cap on
# rounds × jobs², an absolute cap, and the size of the random nudges (s). Measured on
# random 6×3 instances: 50 rounds of ±30 s take 1–4 s and gain up to 2.5 %; more gained little.
IMPROVE_ROUNDS_PER_S = 10.0
IMPROVE_WORK = 40000
IMPROVE_ROUNDS_MAX = 60
IMPROVE_NUDGE_S = 30.0
IMPROVE_MIN_JOBS = 10
# List scheduling lets an AGV stay docked at storage for its next layer only if that
# layer is ready (hardened) within this many seconds: longer would block storage.
STAY_WAIT_MAX_S = 30.0

# Outer wall-clock cap: this multiple of the deterministic budget plus this many seconds (see
# _CpModel.solve). On a busy machine it can end the search first (Schedule.solver_capped).
WALL_CAP_FACTOR = 4.0
WALL_CAP_EXTRA_S = 5.0
# With a wall-clock limit (the user's --time-limit): the share of it the warm start's
# improvement loop may use, and the least wall time a solver round is given once the limit
# has passed (enough to take its hint: every exchange round must still produce a schedule).
WARM_START_SHARE = 0.25
MIN_SOLVE_WALL_S = 0.05


def schedule(recipe: Recipe, plant: Plant, time_limit_s: float = 10.0, agvs=None,
             workers: int = 2, log: bool = False, seed: int = 0, own_bound: bool = True,
             travel: TravelModel | None = None, wall_limit_s: float | None = None) -> Schedule:
    """Solve the recipe on the plant; see the module docstring for the model.
    `own_bound=False` leaves out the analytic lower bound (schedule_bound), which the tests
    use to check that bound against optima proven without it. `travel`: the transit
    windows to schedule with (default: the plant's own TravelModel). `wall_limit_s`: the
    wall time the whole call may take, warm starts and every round included (a user's
    --time-limit; each solver round still stops at its deterministic budget first when the
    machine keeps up, so the result stays reproducible)."""
    started = time.perf_counter()
    recipe.check_colours(plant)
    names = select_agvs(plant, agvs)
    tm = travel if travel is not None else TravelModel(plant)
    jobs = _jobs(recipe, plant)
    if not jobs:
        raise ScheduleError("the recipe has no layers")
    _check_stayers(plant, names, jobs)
    exchanges: list[Exchange] = []
    store_ids = {j.idx: f"{j.piece}.L{j.layer}.store" for j in jobs}
    t0 = time.perf_counter()
    deadline = None if wall_limit_s is None else _Deadline(started, float(wall_limit_s))
    hint = None
    capped = False
    for _round in range(4):
        # Each round gets the same deterministic budget (ARCHITECTURE rule 4: the result
        # must not depend on how fast the machine is); wall time is only a safety cap.
        sol = _solve(jobs, plant, names, tm, time_limit_s, exchanges, hint, workers, log, seed, own_bound,
                     deadline)
        capped = capped or sol.capped
        sched = _extract(sol, jobs, plant, names, tm, exchanges)
        new = plan_exchanges(sched, plant, sol.order, store_ids, names, exchanges)
        if not new:
            break
        exchanges += new
        hint = sol
    sched.solve_s = time.perf_counter() - t0
    if capped and not sched.proven_optimal:
        sched.solver_capped = True
        sched.warnings.append(capped_warning(time_limit_s, wall_limit_s))
    return sched


@dataclass(frozen=True)
class _Deadline:
    """The wall-clock end of one schedule() call (perf_counter seconds)."""
    t0: float
    wall_s: float

    def warm_start_over(self) -> bool:
        return time.perf_counter() > self.t0 + WARM_START_SHARE * self.wall_s

    def solver_wall_s(self, time_limit_s: float) -> float:
        left = self.t0 + self.wall_s - time.perf_counter()
        return max(MIN_SOLVE_WALL_S, min(wall_cap_s(time_limit_s), left))


def wall_cap_s(time_limit_s: float) -> float:
    """The solver's outer wall-clock cap for a deterministic budget of `time_limit_s`."""
    return WALL_CAP_FACTOR * float(time_limit_s) + WALL_CAP_EXTRA_S


def _near_cap(cap_s: float) -> float:
    """A search that ran this long was ended by its wall-clock cap `cap_s` (CP-SAT checks the
    clock between steps, so it stops somewhat before the cap)."""
    return cap_s - max(0.1 * cap_s, 0.2)


def capped_warning(time_limit_s: float, wall_limit_s: float | None = None) -> str:
    """What a schedule says when CP-SAT's wall-clock cap ended its search before its
    deterministic budget: the result then depends on how busy the machine was (and, under a
    user's wall limit, on that limit)."""
    if wall_limit_s is not None and wall_limit_s < wall_cap_s(time_limit_s):
        return (f"the search used the {wall_limit_s:g} s of wall time it was given before its deterministic budget "
                f"of {time_limit_s:g} s: a longer --time-limit (or a less busy machine) may give a shorter "
                "schedule or a higher bound")
    cap = wall_cap_s(time_limit_s)
    cap_text = f"{cap:.0f}" if cap >= 10 else f"{cap:.2g}"
    return (f"the solver stopped at its wall-clock cap ({cap_text} s) before its deterministic "
            f"budget of {time_limit_s:g} s (the machine is busy): on an idle machine the same recipe may get a "
            "shorter schedule or a higher bound")


@dataclass
class _Sol:
    status: str
    makespan: int
    bound: int
    values: dict
    order: dict  # agv -> [job idx]
    raw: list = field(default_factory=list)  # every model variable, for a full hint
    capped: bool = False  # stopped by the wall-clock cap before its deterministic budget


def _solve(jobs, plant, names, tm, time_limit_s, exchanges, hint, workers, log, seed=0, own_bound=True,
           deadline: _Deadline | None = None) -> _Sol:
    """Warm start: complete feasible schedules by list scheduling — dynamic dispatching
    under several priority rules, and the fixed assignment and order of _dispatch (or of
    the previous round) — the best of which is given to CP-SAT as its hint and kept if the
    solver finds nothing better in time."""
    cap = plant.of_type("storage")[0].capacity or len(jobs)
    seq = hint.order if hint else _dispatch(jobs, names, cap)
    starts = [_greedy(jobs, plant, names, tm, seq, exchanges, cap)]
    starts.append(_improve(jobs, plant, names, tm, exchanges, cap, _improve_rounds(time_limit_s, len(jobs)), seed,
                           deadline))
    starts = [g for g in starts if g is not None]
    greedy = min(starts, key=lambda g: g.makespan) if starts else None
    full = _model(jobs, plant, names, tm, time_limit_s, exchanges, None, greedy, workers, log, seed, own_bound,
                  deadline=deadline)
    if full.values and (greedy is None or full.makespan <= greedy.makespan):
        return full
    if greedy is not None:
        greedy.bound = full.bound  # the full model's bound is valid for any schedule
        greedy.status = "FEASIBLE"
        greedy.capped = full.capped
        return greedy
    raise ScheduleError(f"no schedule found within {time_limit_s:.1f} s (solver status {full.status}); "
                        "give more --time-limit")


def _list_constants(plant, tm):
    """What both list schedulers read from the plant, in ticks: storage and mixer names,
    hardening, station clearance, docking per station, transit windows, the storage's
    pick-up (from outside / already docked) and drop-off, the mixer's whole operation."""
    storage = plant.of_type("storage")[0].name
    mixer = plant.of_type("mixing")[0].name
    st_t = plant.stations[storage].times
    return (storage, mixer, ticks(plant.hardening_s), ticks(param(plant, "clear_s")),
            {x: ticks(dock_s(plant, x)) for x in plant.stations}, _windows(tm),
            ticks(st_t["pickup"]), ticks(st_t.get("pickup_docked", st_t["pickup"])), ticks(st_t["dropoff"]),
            ticks(sum(plant.stations[mixer].times.values())))


def _greedy(jobs, plant, names, tm, seq, exchanges, cap) -> "_Sol | None":
    """List scheduling with blocking: each AGV does its jobs in `seq` order; a job starts
    as early as its AGV, its piece (hardened) and the storage capacity allow; at every
    visit the AGV waits docked until the next station is free."""
    storage, mixer, H, clear, d, W, pick, pick_docked, drop, mix_op = _list_constants(plant, tm)
    stagger = _stagger(plant, names)
    exch_after = {e.job: e for e in exchanges}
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
        extra, reach = home[a], 0
        if j in exch_after:
            extra, reach = _exchange_legs(plant, exch_after[j], storage, d, W)
        avail[a] = max(lD + extra, reach)
        order[a].append(j)
    return _Sol("GREEDY", makespan, 0, vals, order)


def _improve_rounds(time_limit_s: float, n_jobs: int) -> int:
    """How many perturbed list schedules _improve tries: a fixed count (not a clock, so the
    result does not depend on the machine), growing with the time limit, and fewer for big
    instances, where one list schedule costs more (about n_jobs² station look-ups)."""
    if n_jobs < IMPROVE_MIN_JOBS:
        return 0  # CP-SAT proves these optimal quickly from the plain list schedule
    return int(min(IMPROVE_ROUNDS_PER_S * time_limit_s, IMPROVE_WORK / max(1, n_jobs) ** 2, IMPROVE_ROUNDS_MAX))


def _improve(jobs, plant, names, tm, exchanges, cap, rounds: int, seed: int,
             deadline: _Deadline | None = None) -> "_Sol | None":
    """The best list schedule over the priority rules, then a simple improvement loop:
    nudge every job's rank by a random amount around the best nudges so far and keep the
    schedule when it is shorter (a seeded generator, so the result is reproducible)."""
    best, rule = None, None
    for w in LIST_TAIL_WEIGHTS:
        for e in (False, True):
            g = _list_schedule(jobs, plant, names, tm, exchanges, cap, w, e)
            if g is not None and (best is None or g.makespan < best.makespan):
                best, rule = g, (w, e)
    if best is None:
        return None
    rng = random.Random(seed)
    nudge = {j.idx: 0.0 for j in jobs}
    for _ in range(rounds):
        if deadline is not None and deadline.warm_start_over():
            break  # the user's wall time: the solver's share must not go to the warm start
        trial = {j: n + rng.uniform(-IMPROVE_NUDGE_S, IMPROVE_NUDGE_S) / SDT for j, n in nudge.items()}
        g = _list_schedule(jobs, plant, names, tm, exchanges, cap, rule[0], rule[1], trial)
        if g is not None and g.makespan <= best.makespan:  # equal: drift along plateaus
            best, nudge = g, trial
    return best


class _Timeline:
    """One station's reserved intervals [a, e) (a visit plus its hand-over margin)."""

    def __init__(self):
        self.ivs: list[tuple[int, int, object]] = []

    def clash(self, a: int, e: int, ignore=None) -> int | None:
        """The end of a reservation overlapping [a, e), or None when it is free."""
        worst = None
        for x, y, tag in self.ivs:
            if tag is not ignore and x < e and a < y:
                worst = y if worst is None else max(worst, y)
        return worst

    def earliest(self, a: int, length: int, ignore=None) -> int:
        while True:
            c = self.clash(a, a + length, ignore)
            if c is None:
                return a
            a = c


def _list_schedule(jobs, plant, names, tm, exchanges, cap, tail_weight: float = 0.0, by_end: bool = False,
                   nudge: dict | None = None) -> "_Sol | None":
    """Warm start by dynamic list scheduling: repeatedly place the (job, AGV, way in) that
    can start its pick-up earliest — with the AGV coming from its park place or, when it is
    still at storage after its last drop-off, staying docked there (the faster docked
    pick-up). Each visit goes into the first gap of its station's timeline; an AGV waits
    docked until the next station is free when it gets there (transits take exactly their
    window, as in the model). `tail_weight` > 0 favours pieces with much work left (their
    remaining layers and hardenings form a chain that must not be left to the end);
    `by_end` ranks by the drop-off instead of the pick-up; `nudge` (job → steps) shifts
    jobs' ranks, for the improvement loop in _improve."""
    ls = _ListScheduler(jobs, plant, names, tm, exchanges)
    tail = ls.tails()
    while ls.todo:
        best = None
        for j in sorted(ls.todo):
            job = jobs[j]
            t_piece = ls.piece_ready(job, cap)
            if t_piece is None:
                continue
            for a in names:
                if j in ls.owner and ls.owner[j] != a:
                    continue
                for way, t0, p_dur, ignore, aD in ls.ways_in(a, t_piece):
                    found = ls.earliest_chain(job, way, t0, p_dur, ignore, aD)
                    if found is None:
                        continue
                    t, endD, o, c = found
                    key = ((endD if by_end else t) - tail_weight * tail[j] + (nudge or {}).get(j, 0), endD, 0 if way == "stay" else 1, j, names.index(a))
                    if best is None or key < best[0]:
                        best = (key, j, a, way, o, c)
        if best is None:
            return None
        ls.place(*best[1:])
    return _Sol("GREEDY", ls.makespan, 0, ls.vals, ls.order)


class _ListScheduler:
    """The state of one list schedule: each station's timeline, each AGV's last job, the
    pieces' progress and the values placed so far (the names of the model's variables)."""

    def __init__(self, jobs, plant, names, tm, exchanges):
        self.jobs, self.plant, self.names = jobs, plant, names
        (self.storage, self.mixer, self.H, self.clear, self.d, self.W, self.pick, self.pick_docked,
         self.drop, self.mix_op) = _list_constants(plant, tm)
        stagger = _stagger(plant, names)
        self.exch_after = {e.job: e for e in exchanges}
        self.owner = {e.job: e.role for e in exchanges}
        self.home, self.first = {}, {}
        for a in names:
            init, to_st, self.home[a] = _home_legs(plant, a, self.storage, self.d, self.W, stagger)
            self.first[a] = init + to_st
        self.tl = {x: _Timeline() for x in plant.stations}
        self.last: dict[str, tuple | None] = {a: None for a in names}  # (job, drop-off arrival, its reservation, may stay)
        self.vals, self.order = {}, {a: [] for a in names}
        self.ready: dict[str, int] = {}
        self.next_layer: dict[str, int] = {}
        self.piece_end: dict[str, int] = {}
        self.started: list[str] = []
        self.todo = {j.idx for j in jobs}
        self.makespan = 0

    def tails(self) -> dict[int, int]:
        """Per job: an estimate of its piece's work from this layer on (visits, transits,
        hardenings)."""
        storage, mixer, d, W, jobs = self.storage, self.mixer, self.d, self.W, self.jobs
        est = {}
        for job in jobs:
            legs = sum(W(x, y) for x, y in zip([storage] + [f for f, _, _ in job.fills] + [mixer],
                                                [f for f, _, _ in job.fills] + [mixer, storage]))
            est[job.idx] = (2 * d[storage] + self.pick + legs + sum(2 * d[f] + ticks(op) for f, op, _ in job.fills)
                            + 2 * d[mixer] + self.mix_op + d[storage] + self.drop + self.H)
        return {job.idx: sum(est[x.idx] for x in jobs if x.piece == job.piece and x.layer >= job.layer) for job in jobs}

    def piece_ready(self, job, cap: int) -> int | None:
        """When the job's piece may start it (its previous layer hardened, a storage place
        for a new piece), or None when it cannot be placed now."""
        if self.next_layer.get(job.piece, 0) != job.layer:
            return None
        t_piece = self.ready.get(job.piece, 0)
        if job.layer == 0 and job.piece not in self.started:
            busy = sorted(self.piece_end.get(p, None) or 10 ** 9 for p in self.started)
            if len(busy) >= cap:
                t_piece = max(t_piece, busy[len(busy) - cap])
                if t_piece >= 10 ** 9:
                    return None
        return t_piece

    def ways_in(self, a: str, t_piece: int) -> list[tuple]:
        """How AGV `a` can come to its next pick-up: (way, earliest start, pick-up length,
        the reservation it may ignore, its last drop-off arrival) — from home (after an
        exchange, from the exchange), or staying docked at storage after its last job."""
        d, storage, drop, pick = self.d, self.storage, self.drop, self.pick
        lst = self.last[a]
        if lst is None:
            return [("home", max(self.first[a], t_piece), 2 * d[storage] + pick, None, None)]
        lj, aD, tag, may_stay = lst
        e = self.exch_after.get(lj)
        if e is not None:
            extra, reach = _exchange_legs(self.plant, e, storage, d, self.W)
            return [("home", max(aD + 2 * d[storage] + drop + extra, reach, t_piece), 2 * d[storage] + pick, None, aD)]
        options = [("home", max(aD + 2 * d[storage] + drop + self.home[a], t_piece), 2 * d[storage] + pick, None, aD)]
        if may_stay:
            options.append(("stay", max(aD + d[storage] + drop, t_piece), self.pick_docked + d[storage], tag, aD))
        return options

    def chain(self, job, o, arr, p_dur, ignore):
        """Visits of `job` (fill order o) from a pick-up arrival; None if the pick-up
        cannot happen then. Returns [(key, station, arrive, leave)]."""
        d, tl, W, clear = self.d, self.tl, self.W, self.clear
        fills = list(enumerate(job.fills))
        if len(fills) == 2 and not o:
            fills = fills[::-1]
        plan = [("P", self.storage, p_dur)] + [(f"F{k}", f, 2 * d[f] + ticks(op)) for k, (f, op, _) in fills] \
            + [("M", self.mixer, 2 * d[self.mixer] + self.mix_op), ("D", self.storage, 2 * d[self.storage] + self.drop)]
        if tl[self.storage].clash(arr, arr + p_dur + clear, ignore) is not None:
            return None
        out = []
        for n, (key, st, dur) in enumerate(plan):
            leave = arr + dur
            if n + 1 < len(plan):
                nkey, nst, ndur = plan[n + 1]
                w = W(st, nst)
                # Wait docked here until the next station is free on arrival — if this
                # station is not due to anyone else meanwhile.
                leave = tl[nst].earliest(leave + w, ndur + clear, ignore) - w
                if tl[st].clash(arr, leave + clear, ignore) is not None:
                    return None
                out.append((key, st, arr, leave))
                arr = leave + w
            else:
                out.append((key, st, arr, leave))
        return out

    def earliest_chain(self, job, way: str, t0: int, p_dur: int, ignore, aD):
        """The earliest pick-up from `t0` on that this way in allows, with the job's best
        fill order: (pick-up start, drop-off end, order, visits), or None."""
        storage, tl = self.storage, self.tl
        if way == "stay" and t0 - (aD + self.d[storage] + self.drop) > ticks(STAY_WAIT_MAX_S):
            return None  # do not block storage for long
        orders = (1, 0) if len(job.fills) == 2 else (1,)
        t = t0
        for _ in range(200):
            if way == "stay":
                res = []
                for o in orders:
                    c = self.chain(job, o, t, p_dur, ignore)
                    if c is not None and tl[storage].clash(aD, t, ignore) is None:
                        res.append((c[-1][3], o, c))
                if not res:
                    return None
            else:
                res = []
                for o in orders:
                    c = self.chain(job, o, t, p_dur, None)
                    if c is not None:
                        res.append((c[-1][3], o, c))
                if not res:
                    nt = tl[storage].clash(t, t + p_dur + self.clear)
                    t = (nt if nt is not None and nt > t else t + 1)
                    continue
            endD, o, c = min(res)
            return t, endD, o, c
        return None

    def place(self, j: int, a: str, way: str, o: int, c) -> None:
        """Put job j on AGV a: reserve its visits, record its values, advance its piece."""
        storage, tl, vals = self.storage, self.tl, self.vals
        t = c[0][2]
        job = self.jobs[j]
        self.todo.discard(j)
        self.next_layer[job.piece] = job.layer + 1
        if job.piece not in self.started:
            self.started.append(job.piece)
        if way == "stay":
            lj, aD, tag, _ = self.last[a]
            tl[storage].ivs = [iv for iv in tl[storage].ivs if iv[2] is not tag]
            vals[(lj, "D")] = (aD, t)
            vals[("stay_out", lj)] = 1
            tl[storage].ivs.append((aD, t, ("Dstay", lj)))
        tag = ("D", j)
        for key, st, arr, leave in c:
            vals[(j, key)] = (arr, leave)
            tl[st].ivs.append((arr, leave + self.clear, tag if key == "D" else (key, j)))
        aD = vals[(j, "D")][0]
        h = aD + self.d[storage] + self.drop
        vals[("h", j)], vals[("stay_in", j)], vals[("stay_out", j)], vals[("order", j)] = h, int(way == "stay"), 0, o
        self.ready[job.piece] = h + self.H
        if job.layer == max(x.layer for x in self.jobs if x.piece == job.piece):
            self.piece_end[job.piece] = h + self.H
        self.makespan = max(self.makespan, h + self.H)
        self.last[a] = (j, aD, tag, j not in self.exch_after)
        self.order[a].append(j)


def _model(jobs, plant, names, tm, time_limit_s, exchanges, fix, full_hint, workers, log, seed=0,
           use_own_bound: bool = True, fix_hint: bool = False, deadline: _Deadline | None = None) -> _Sol:
    """The CP-SAT model (module docstring). `fix_hint` fixes every hinted variable to the
    hint (tests use it to check that a warm start is a feasible schedule of this model)."""
    cm = _CpModel(jobs, plant, names, tm, exchanges)
    cm.add_jobs()
    cm.add_stations_and_pieces()
    cm.add_agv_circuits()
    own_bound = cm.add_bounds(use_own_bound)
    cm.assign_jobs()
    if fix is not None:
        cm.fix_assignment(fix)
    cm.add_hint(full_hint)
    return cm.solve(time_limit_s, workers, log, seed, fix_hint, own_bound if use_own_bound else None, deadline)


class _CpModel:
    """The variables and constraints of `_model`, built in named steps (always in the order
    `_model` calls them: CP-SAT's search depends on the order of the model's variables)."""

    def __init__(self, jobs, plant, names, tm, exchanges):
        self.jobs, self.plant, self.names, self.exchanges = jobs, plant, names, exchanges
        self.storage = storage = plant.of_type("storage")[0].name
        self.mixer = mixer = plant.of_type("mixing")[0].name
        st_t = plant.stations[storage].times
        self.mix_op = sum(plant.stations[mixer].times.values())
        self.H = H = ticks(plant.hardening_s)
        self.clear = clear = ticks(param(plant, "clear_s"))
        self.d = d = {s: ticks(dock_s(plant, s)) for s in plant.stations}
        self.pick = pick = ticks(st_t["pickup"])
        self.pick_docked = ticks(st_t.get("pickup_docked", st_t["pickup"]))
        self.drop = drop = ticks(st_t["dropoff"])
        self.W = W = _windows(tm)
        self.n = n = len(jobs)
        self.m = m = cp_model.CpModel()

        # Horizon: everything one after the other.
        per_job = 2 * (d[storage] * 2 + pick + drop) + sum(2 * d[f] + ticks(op) for j in jobs for f, op, _ in j.fills) // max(1, n) \
            + 2 * d[mixer] + ticks(self.mix_op) + 4 * max(W(storage, mixer), 1) + 4 * max((W(storage, park_place(plant, plant.agv(a))) for a in names), default=0) + H
        # Generous: every job alone, one after the other, with every hand-over margin.
        self.horizon = (per_job + 6 * clear) * n + 10 * ticks(param(plant, "exchange_s")) + 1000

        self.station_ivs: dict[str, list] = {s: [] for s in plant.stations}
        self.V = {}  # (job, name) -> (arrive, leave)
        self.stay_in = {j.idx: m.NewBoolVar(f"stay_in{j.idx}") for j in jobs}
        self.stay_out = {j.idx: m.NewBoolVar(f"stay_out{j.idx}") for j in jobs}
        self.order = {}
        self.harden = {}
        self.busy_ivs = []
        self.busy = {}
        self.min_busies = []

    def NV(self, nm):
        return self.m.NewIntVar(0, self.horizon, nm)

    def iv(self, a, e, nm):
        sz = self.NV(f"sz_{nm}")
        self.m.Add(sz == e - a)
        return self.m.NewIntervalVar(a, sz, e, nm)

    def visit(self, j, key, station, min_size_expr, end_extra):
        m = self.m
        a, l, e = self.NV(f"a{j}{key}"), self.NV(f"l{j}{key}"), self.NV(f"e{j}{key}")
        m.Add(l - a >= min_size_expr)
        m.Add(e == l + end_extra)
        self.station_ivs[station].append(self.iv(a, e, f"iv{j}{key}"))
        self.V[(j, key)] = (a, l)
        return a, l

    def add_jobs(self):
        """Each job's station visits, its transits between them and its busy interval."""
        m, d, W, storage, mixer, clear = self.m, self.d, self.W, self.storage, self.mixer, self.clear
        pick, pick_docked, drop = self.pick, self.pick_docked, self.drop
        stay_in, stay_out = self.stay_in, self.stay_out
        for job in self.jobs:
            j = job.idx
            aP, lP = self.visit(j, "P", storage, (d[storage] + pick + d[storage]) - (d[storage] + pick - pick_docked) * stay_in[j], clear)
            fills = []
            for k, (f, op, _) in enumerate(job.fills):
                fills.append((f,) + self.visit(j, f"F{k}", f, 2 * d[f] + ticks(op), clear))
            aM, lM = self.visit(j, "M", mixer, 2 * d[mixer] + ticks(self.mix_op), clear)
            aD, lD = self.visit(j, "D", storage, d[storage] + drop + d[storage] - d[storage] * stay_out[j], clear - clear * stay_out[j])
            if len(fills) == 1:
                f, aF, lF = fills[0]
                m.Add(aF == lP + W(storage, f))
                m.Add(aM == lF + W(f, mixer))
            else:
                (f1, a1, l1), (f2, a2, l2) = fills
                o = m.NewBoolVar(f"o{j}")
                self.order[j] = o
                m.Add(a1 == lP + W(storage, f1)).OnlyEnforceIf(o)
                m.Add(a2 == l1 + W(f1, f2)).OnlyEnforceIf(o)
                m.Add(aM == l2 + W(f2, mixer)).OnlyEnforceIf(o)
                m.Add(a2 == lP + W(storage, f2)).OnlyEnforceIf(o.Not())
                m.Add(a1 == l2 + W(f2, f1)).OnlyEnforceIf(o.Not())
                m.Add(aM == l1 + W(f1, mixer)).OnlyEnforceIf(o.Not())
            m.Add(aD == lM + W(mixer, storage))
            h = self.NV(f"h{j}")
            m.Add(h == aD + d[storage] + drop)
            self.harden[j] = h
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
                + 2 * d[mixer] + ticks(self.mix_op) + W(mixer, storage) + d[storage] + drop
            self.min_busies.append(min_busy)
            bsz = self.NV(f"bsz{j}")
            m.Add(bsz == lD - aP)
            m.Add(bsz >= min_busy)
            self.busy[j] = (aP, bsz, lD)
            self.busy_ivs.append(m.NewIntervalVar(aP, bsz, lD, f"busy{j}"))

    def add_stations_and_pieces(self):
        """No overlap per station; layers of a piece in order; storage capacity; at most
        |AGVs| jobs at once; identical pieces in recipe order; exchanges leave storage."""
        m, V, harden, H = self.m, self.V, self.harden, self.H
        for s, ivs in self.station_ivs.items():
            if len(ivs) > 1:
                m.AddNoOverlap(ivs)
        # Layers in order; storage capacity over pieces in progress.
        self.makespan = makespan = self.NV("makespan")
        pieces: dict[str, list[_Job]] = {}
        for job in self.jobs:
            pieces.setdefault(job.piece, []).append(job)
        piece_ivs = []
        for pj in pieces.values():
            for a, b in zip(pj, pj[1:]):
                m.Add(V[(b.idx, "P")][0] >= harden[a.idx] + H)
            first, last = V[(pj[0].idx, "P")][0], harden[pj[-1].idx] + H
            m.Add(makespan >= last)
            pe = self.NV(f"pe{pj[0].idx}")
            m.Add(pe == last)
            piece_ivs.append(self.iv(first, pe, f"piece{pj[0].idx}"))
        cap = self.plant.of_type("storage")[0].capacity or len(pieces)
        if len(pieces) > cap:
            m.AddCumulative(piece_ivs, [1] * len(piece_ivs), cap)
        # Redundant: at most |AGVs| jobs in progress at once (strengthens the bound).
        m.AddCumulative(self.busy_ivs, [1] * self.n, len(self.names))
        # Symmetry: pieces with the same layers are interchangeable (swap their whole
        # schedules), so start them in recipe order — unless an exchange is tied to one.
        exch_jobs = {e.job for e in self.exchanges}
        for group in _identical_pieces(pieces, exch_jobs):
            for p, q in zip(group, group[1:]):
                m.Add(V[(p[0].idx, "P")][0] <= V[(q[0].idx, "P")][0])

        self.exch_after = {e.job: e for e in self.exchanges}
        self.exch_legs = {}
        for e in self.exchanges:
            self.exch_legs[e.job] = _exchange_legs(self.plant, e, self.storage, self.d, self.W)
            m.Add(self.stay_out[e.job] == 0)  # the low AGV leaves storage

    def add_agv_circuits(self):
        """Per AGV a circuit over the jobs it takes: its first job after its start-up legs,
        between two jobs either staying docked at storage or a trip home and back."""
        m, V, jobs, exch_after = self.m, self.V, self.jobs, self.exch_after
        self.stagger = _stagger(self.plant, self.names)
        self.arcs_all = {}
        self.stay_arc = {}
        self.stay_lits_in = {j.idx: [] for j in jobs}
        self.stay_lits_out = {j.idx: [] for j in jobs}
        self.stays, self.stay_arcs = {}, {}  # (i, k) -> the stay literal, and the AGVs' arcs i -> k
        self.x = x = {}
        for a in self.names:
            init, to_st, home = _home_legs(self.plant, a, self.storage, self.d, self.W, self.stagger)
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
                if j in exch_after and exch_after[j].role != a:
                    m.Add(xa == 0)
            for ji in jobs:
                for jk in jobs:
                    i, k = ji.idx, jk.idx
                    if i == k or (ji.piece == jk.piece and ji.layer > jk.layer):
                        continue
                    lit = m.NewBoolVar(f"arc{i}_{k}_{a}")
                    arcs.append((i + 1, k + 1, lit))
                    self.arcs_all[(a, i, k)] = lit
                    lD, aP = V[(i, "D")][1], V[(k, "P")][0]
                    if i in exch_after:
                        extra, reach = self.exch_legs[i]
                        m.Add(aP >= lD + extra).OnlyEnforceIf(lit)
                        if reach:
                            m.Add(aP >= reach).OnlyEnforceIf(lit)
                        continue
                    s = self.stay(i, k)
                    self.stay_arc[(a, i, k)] = s
                    self.stay_arcs[(i, k)].append(lit)
                    m.Add(aP >= lD + home).OnlyEnforceIf([lit, s.Not()])
            m.AddCircuit(arcs)
        for (i, k), lits in self.stay_arcs.items():
            m.AddBoolOr(lits).OnlyEnforceIf(self.stays[(i, k)])  # a stay joins two jobs of one AGV

    def stay(self, i: int, k: int):
        """The literal 'the AGV that drops job i off stays docked and picks job k up': one per
        pair of jobs, shared by the AGVs' circuits (one literal per AGV and pair made the model
        a fifth to a third slower per deterministic second, to the same schedules)."""
        if (i, k) not in self.stays:
            s = self.m.NewBoolVar(f"stay{i}_{k}")
            self.stays[(i, k)] = s
            self.stay_arcs[(i, k)] = []
            self.stay_lits_in[k].append(s)
            self.stay_lits_out[i].append(s)
            self.m.Add(self.V[(k, "P")][0] == self.V[(i, "D")][1]).OnlyEnforceIf(s)
        return self.stays[(i, k)]

    def add_bounds(self, use_own_bound: bool) -> int:
        """A bound of our own (schedule_bound): the AGVs' busy time, their start-up through
        the one storage dock and their last drop-offs there, and the last hardening."""
        d, storage, W, H, clear = self.d, self.storage, self.W, self.H, self.clear
        releases = [sum(_home_legs(self.plant, a, storage, d, W, self.stagger)[:2]) for a in self.names]
        visits = StorageVisits(pickup=2 * d[storage] + self.pick + clear, dropoff=2 * d[storage] + self.drop + clear,
                               stay_saving=(d[storage] + self.pick - self.pick_docked) + (d[storage] + clear),
                               after_last=d[storage] + self.drop + H)
        home = min(_home_legs(self.plant, a, storage, d, W, self.stagger)[2] for a in self.names)
        own_bound = agv_storage_bound(releases, self.n, sum(self.min_busies), first_extra=d[storage] + self.pick - self.pick_docked,
                                      start_block=visits.pickup, end_block=visits.dropoff, hardening=H, home=home,
                                      free_moves=len(self.exchanges), storage=visits)
        own_bound = max(own_bound, _station_bounds(self.jobs, self.plant, d, W, releases, H, clear, self.min_busies))
        if use_own_bound:
            self.m.Add(self.makespan >= own_bound)
        return own_bound

    def assign_jobs(self):
        """Each job's busy interval is present on exactly the AGV that does it; the stay
        literals agree with the arcs; minimise the makespan."""
        m, x, jobs = self.m, self.x, self.jobs
        for a in self.names:
            m.AddNoOverlap([m.NewOptionalIntervalVar(*self.busy[j.idx], x[(j.idx, a)], f"busy{j.idx}_{a}") for j in jobs])
        for job in jobs:
            j = job.idx
            m.AddExactlyOne(x[(j, a)] for a in self.names)
            m.Add(self.stay_in[j] == sum(self.stay_lits_in[j]))
            m.Add(self.stay_out[j] == sum(self.stay_lits_out[j]))
        m.Minimize(self.makespan)

    def fix_assignment(self, fix):
        """Fix which AGV does which jobs in which order, with no stays at storage."""
        m = self.m
        for a, js in fix.items():
            for j in range(self.n):
                m.Add(self.x[(j, a)] == int(j in js))
            for i, k in zip(js, js[1:]):
                if (a, i, k) in self.arcs_all:
                    m.Add(self.arcs_all[(a, i, k)] == 1)
        for lits in self.stay_lits_in.values():
            for lit in lits:
                m.Add(lit == 0)

    def add_hint(self, full_hint):
        """A complete hint from a list schedule (a _Sol), or each fill order's first choice."""
        m = self.m
        if full_hint is None:
            for o in self.order.values():
                m.AddHint(o, 1)
            return
        hv = full_hint.values
        for (j, key), (a_, l_) in self.V.items():
            m.AddHint(a_, hv[(j, key)][0])
            m.AddHint(l_, hv[(j, key)][1])
        for j in self.harden:
            m.AddHint(self.harden[j], hv[("h", j)])
            m.AddHint(self.stay_in[j], hv[("stay_in", j)])
            m.AddHint(self.stay_out[j], hv[("stay_out", j)])
        for j, o in self.order.items():
            m.AddHint(o, hv[("order", j)])
        for a in self.names:
            js = full_hint.order[a]
            for j in range(self.n):
                m.AddHint(self.x[(j, a)], int(j in js))
            for i, k in zip(js, js[1:]):
                if (a, i, k) in self.arcs_all:
                    m.AddHint(self.arcs_all[(a, i, k)], 1)
                if (a, i, k) in self.stay_arc:
                    m.AddHint(self.stay_arc[(a, i, k)], hv[("stay_in", k)])
        m.AddHint(self.makespan, full_hint.makespan)

    def solve(self, time_limit_s, workers, log, seed, fix_hint, own_bound, deadline=None) -> _Sol:
        """Solve and read the solution back; `own_bound` (when given) raises the reported
        bound."""
        solver = cp_model.CpSolver()
        # Deterministic search: a budget in CP-SAT's deterministic time units and interleaved
        # workers (the same subsolver batches in the same order whatever the thread timing), so
        # the same recipe, plant and seed give the same schedule in every process.  The
        # wall-clock limit is only an outer safety cap that a normal solve never reaches.
        solver.parameters.max_deterministic_time = float(time_limit_s)
        solver.parameters.max_time_in_seconds = (wall_cap_s(time_limit_s) if deadline is None
                                                 else deadline.solver_wall_s(time_limit_s))
        solver.parameters.num_workers = workers
        solver.parameters.interleave_search = True
        solver.parameters.log_search_progress = log
        solver.parameters.random_seed = seed
        solver.parameters.fix_variables_to_their_hinted_value = fix_hint
        st = _solve_interruptibly(solver, self.m)
        # Not proven and (nearly: CP-SAT stops a little early) as long as the cap: the wall clock
        # ended it, not the deterministic budget.
        capped = (st not in (cp_model.OPTIMAL, cp_model.INFEASIBLE)
                  and solver.WallTime() >= _near_cap(solver.parameters.max_time_in_seconds))
        bound = int(math.floor(solver.BestObjectiveBound() + 1e-6))
        if own_bound is not None:
            # Proven whatever the solver got to (on a loaded machine its wall-clock cap can stop
            # it before it has a bound of its own).
            bound = max(bound, own_bound)
        if st not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            return _Sol(solver.StatusName(st), 0, bound, {}, {}, capped=capped)
        vals = {}
        for (j, key), (a, l) in self.V.items():
            vals[(j, key)] = (solver.Value(a), solver.Value(l))
        for j in self.harden:
            vals[("h", j)] = solver.Value(self.harden[j])
            vals[("stay_in", j)] = solver.Value(self.stay_in[j])
            vals[("stay_out", j)] = solver.Value(self.stay_out[j])
            vals[("order", j)] = solver.Value(self.order[j]) if j in self.order else 1
        names, x = self.names, self.x
        agv_of = {j.idx: next(a for a in names if solver.Value(x[(j.idx, a)])) for j in self.jobs}
        seqs = {a: sorted((j for j, b in agv_of.items() if b == a), key=lambda j: vals[(j, "P")][0]) for a in names}
        sol = _Sol(solver.StatusName(st), solver.Value(self.makespan), bound, vals, seqs, capped=capped)
        sol.raw = list(solver.ResponseProto().solution)
        return sol


def _solve_interruptibly(solver: cp_model.CpSolver, model: cp_model.CpModel) -> int:
    """solver.Solve(model), with Ctrl-C stopping the search and reaching the caller as
    KeyboardInterrupt. CP-SAT's own SIGINT catching would end the search as if its time limit
    had been reached, and the command would go on with the schedule found so far: `pipeless
    plan` would exit 0, and a run would start driving the robots after Ctrl-C. Python takes
    signals only in its main thread, so the solve runs in a worker while the main thread
    waits where a KeyboardInterrupt can reach it."""
    solver.parameters.catch_sigint_signal = False
    if threading.current_thread() is not threading.main_thread():
        return solver.Solve(model)
    done, out = threading.Event(), {}

    def work() -> None:
        try:
            out["status"] = solver.Solve(model)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller below
            out["error"] = exc
        finally:
            done.set()

    threading.Thread(target=work, name="cp-sat", daemon=True).start()
    try:
        while not done.wait(0.1):
            pass
    except KeyboardInterrupt:
        solver.StopSearch()
        done.wait()
        raise
    if "error" in out:
        raise out["error"]
    return out["status"]


def _station_bounds(jobs, plant, d, W, releases, H, clear, min_busies) -> int:
    """schedule_bound.station_bound for the mixer and each filling station. A job's head at
    a station: the earliest release, the piece's earlier layers (each at least its
    `min_busies` entry from pick-up to drop-off, then hardened), a pick-up (the earliest of
    all is one from outside, a docked one follows a drop-off), then the shortest way there;
    its tail: the rest of the layer from the visit's start to the end of its hardening, then
    the piece's later layers likewise."""
    storage = plant.of_type("storage")[0].name
    mixer = plant.of_type("mixing")[0].name
    st_t = plant.stations[storage].times
    pick, pick_docked = ticks(st_t["pickup"]), ticks(st_t.get("pickup_docked", st_t["pickup"]))
    drop = ticks(st_t["dropoff"])
    mix_visit = 2 * d[mixer] + ticks(sum(plant.stations[mixer].times.values()))
    r0 = min(releases) if releases else 0
    after_mixer = W(mixer, storage) + d[storage] + drop + H
    per: dict[str, tuple[list, list, list]] = {}
    before: dict[int, int] = {}  # job → least time its piece's earlier layers take, hardening included
    after: dict[int, int] = {}  # job → the same for the later layers
    pieces: dict[str, list] = {}
    for job in jobs:
        pieces.setdefault(job.piece, []).append(job)
    for pj in pieces.values():
        cycle = [min_busies[j.idx] + H for j in pj]
        for q, job in enumerate(pj):
            before[job.idx], after[job.idx] = sum(cycle[:q]), sum(cycle[q + 1:])

    def add(station, head, visit, tail):
        hs, vs, ts = per.setdefault(station, ([], [], []))
        hs.append(head)
        vs.append(visit)
        ts.append(tail)

    for job in jobs:
        # At the earliest: released, the piece's earlier layers done, picked up (the very
        # first pick-up at storage is one from outside: a docked one follows a drop-off), undocked.
        start = r0 + before[job.idx] + max(pick + 2 * d[storage], pick_docked + d[storage])
        fills = [(f, 2 * d[f] + ticks(op)) for f, op, _ in job.fills]
        orders = [fills] if len(fills) == 1 else [fills, fills[::-1]]
        heads: dict[str, int] = {}
        tails: dict[str, int] = {}
        for o in orders:
            places = [storage] + [f for f, _ in o] + [mixer]
            t = start
            for i, (f, v) in enumerate(o):
                t += W(places[i], f)
                heads[f] = min(heads.get(f, t), t)
                rest = sum(x for _, x in o[i:]) + sum(W(places[q], places[q + 1]) for q in range(i + 1, len(places) - 1))
                tails[f] = min(tails.get(f, rest + mix_visit + after_mixer), rest + mix_visit + after_mixer)
                t += v
            t += W(places[-2], mixer)
            heads[mixer] = min(heads.get(mixer, t), t)
        add(mixer, heads[mixer], mix_visit, mix_visit + after_mixer + after[job.idx])
        for f, v in fills:
            add(f, heads[f], v, tails[f] + after[job.idx])
    return max((station_bound(hs, vs, ts, clear) for hs, vs, ts in per.values()), default=0)


def _exchange_legs(plant: Plant, e: Exchange, storage: str, d, W) -> tuple[int, int]:
    """(least steps from the exchange job's drop-off departure to the role's next pick-up
    arrival, earliest step of that arrival). A trip: to the charger, exchange, to the
    role's park place and to storage. A swap: no delay of its own (storage's hand-over
    margin applies), but the spare has to get from its start place to storage."""
    if e.spare is None:
        ch, pk = e.charger, park_place(plant, plant.agv(e.role))
        return (W(storage, ch) + 2 * d[ch] + ticks(param(plant, "exchange_s")) + W(ch, pk)
                + (2 * d[pk] if pk in plant.stations else 0) + W(pk, storage)), 0
    sp = start_place(plant, e.spare)
    return 0, (d[sp] if sp in plant.stations else 0) + W(sp, storage)


def _identical_pieces(pieces: dict[str, list[_Job]], skip_jobs: set[int]) -> list[list[list[_Job]]]:
    """Groups (in recipe order) of pieces whose layers need the same stations for the same
    times; pieces with a job in `skip_jobs` are left out."""
    groups: dict[tuple, list[list[_Job]]] = {}
    for pj in pieces.values():
        if any(j.idx in skip_jobs for j in pj):
            continue
        sig = tuple(tuple(sorted((f, ticks(op)) for f, op, _ in j.fills)) for j in pj)
        groups.setdefault(sig, []).append(pj)
    return [g for g in groups.values() if len(g) > 1]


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


def _idle_moves(plant: Plant, names: list[str], exchanges, d, W) -> list[Task]:
    """AGVs the schedule gives no work still belong to the plan: each one that may be moved
    and has a park place of its own drives there at the start (undocking first if it starts
    docked), after the working AGVs have left for theirs, so that it stands in no lane and
    on no working AGV's way. A spare that may swap in, or an AGV with no park place (or one
    that may not be moved), stays where it is: a standing obstacle the router goes around."""
    swapping = {e.spare for e in exchanges if e.spare}
    movers = [a for a in names if park_place(plant, plant.agv(a)) != start_place(plant, a)]
    out: list[Task] = []
    S = lambda k: round(k * SDT, 3)  # noqa: E731
    for agv in plant.agvs:
        a = agv.name
        start, pk = start_place(plant, a), park_place(plant, agv)
        if a in names or a in swapping or not agv.movable or start == pk:
            continue
        t = len(movers) * ticks(5.0)
        movers.append(a)
        if start in plant.stations:
            out.append(Task(f"{a}.undock0", None, None, "travel", None, a, S(t), S(t + d[start]),
                            {"from": start, "to": start, "undock": True}))
            t += d[start]
        out.append(Task(f"{a}.to_park", None, None, "travel", None, a, S(t), S(t + W(start, pk)), {"from": start, "to": pk}))
        if pk in plant.stations:
            t += W(start, pk)
            out.append(Task(f"{a}.dock_park", None, None, "travel", None, a, S(t), S(t + d[pk]), {"from": pk, "to": pk, "dock": True}))
    return out


def _check_stayers(plant: Plant, names: list[str], jobs: list[_Job]) -> None:
    """An AGV that may not be moved, docked in the lane of a station the recipe needs, keeps
    every other AGV from docking there: say so before solving, at the AGV's line of the
    plant file, instead of letting the checker find two AGVs touching in the lane. (One that
    may be moved gets out first: plan.make_plan plans such a plant from its state.)"""
    needed = {s.name for s in plant.of_type("storage") + plant.of_type("mixing")}
    needed |= {st for j in jobs for st, _op, _ml in j.fills}
    for i, agv in enumerate(plant.agvs):
        if agv.movable or agv.name in names or agv.start_docked not in needed:
            continue
        raise StayerBlocksStation(f"{plant_line(plant, ('agvs', i), agv.name)}: {agv.name} starts docked at "
                                  f"{agv.start_docked!r}, which this recipe needs, and may not be moved "
                                  "(movable: false), so no other AGV could dock there: move it out of that "
                                  "lane first")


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


def _extract(sol: _Sol, jobs, plant: Plant, names, tm: TravelModel, exchanges) -> Schedule:
    """The solution as the Schedule's tasks: per AGV its way out of its start, then per job
    its way to storage, the job's visits and hardening, and its way home (or to a charger)."""
    w = _TaskWriter(sol, plant, names, tm, exchanges)
    for a in names:
        pk = park_place(plant, plant.agv(a))
        w.leave_start(a, pk)
        prev = None
        phys = physical_agv(sol.order[a], exchanges, a)
        for j in sol.order[a]:
            job = jobs[j]
            who = phys[j]
            w.to_pickup(job, who, pk, None if prev is None else phys[prev])
            if not w.job_visits(job, who):
                w.after_job(job, who, a, pk)
            prev = j
    tasks = w.tasks
    tasks.extend(_idle_moves(plant, names, exchanges, w.d, w.W))
    tasks.sort(key=lambda t: (t.start, t.end, t.id))
    ms = sol.makespan
    gap = (ms - sol.bound) / ms if ms > 0 else 0.0
    spares = [e.spare for e in exchanges if e.spare]
    # A bound that meets the makespan proves it optimal, whoever proved the bound.
    proven = sol.status == "OPTIMAL" or sol.bound >= ms
    sched = Schedule(tasks, _S(ms), _S(sol.bound), max(0.0, gap), proven, sol.status, 0.0, list(names) + spares)
    return sched


def _S(k: int) -> float:
    """Scheduler steps → seconds."""
    return round(k * SDT, 3)


class _TaskWriter:
    """Writes a solution's tasks (see _extract), one named part of an AGV's timeline at a time."""

    def __init__(self, sol: _Sol, plant: Plant, names, tm: TravelModel, exchanges) -> None:
        self.plant, self.names, self.exchanges = plant, names, exchanges
        self.storage = plant.of_type("storage")[0].name
        self.mixer = plant.of_type("mixing")[0].name
        self.st_t = plant.stations[self.storage].times
        self.H = ticks(plant.hardening_s)
        self.d = {s: ticks(dock_s(plant, s)) for s in plant.stations}
        self.W = _windows(tm)
        self.v = sol.values
        self.tasks: list[Task] = []
        self.exch_after = {e.job: e for e in exchanges}

    def station_task(self, tid, job, kind, station, agv, a, l, dock, op, undock, extra=None):
        det = {"dock_s": _S(dock), "op_s": _S(op), "undock_s": _S(undock)}
        det.update(extra or {})
        self.tasks.append(Task(tid, job.piece if job else None, job.layer if job else None, kind, station, agv, _S(a), _S(l), det))

    def travel(self, tid, job, agv, a_place, b_place, t):
        w = self.W(a_place, b_place)
        self.tasks.append(Task(tid, job.piece if job else None, job.layer if job else None, "travel", None, agv, _S(t), _S(t + w),
                               {"from": a_place, "to": b_place}))
        return t + w

    def leave_start(self, a: str, pk: str) -> None:
        """From the AGV's start (undocking if it starts docked) to its park place."""
        plant, d = self.plant, self.d
        start = plant.agv(a).start_docked or f"start:{a}"
        if start == pk:
            return
        t = _stagger(plant, self.names)[a]
        if start in plant.stations:
            self.tasks.append(Task(f"{a}.undock0", None, None, "travel", None, a, _S(t), _S(t + d[start]), {"from": start, "to": start, "undock": True}))
            t += d[start]
        self.travel(f"{a}.to_park", None, a, start, pk, t)

    def to_pickup(self, job, who: str, pk: str, prev_who: str | None) -> None:
        """How `who` gets to the job's pick-up: a spare taking over from its start place,
        from the park place, or nothing (it stayed docked at storage)."""
        plant, d, W, storage, v = self.plant, self.d, self.W, self.storage, self.v
        j = job.idx
        aP, _ = v[(j, "P")]
        if prev_who is not None and prev_who != who:
            # A spare takes over: from its start place (undocking) straight to storage.
            sp = start_place(plant, who)
            t = aP - W(sp, storage)
            if sp in plant.stations:
                self.tasks.append(Task(f"{job.piece}.L{job.layer}.{who}_undock", job.piece, job.layer, "travel", None, who,
                                       _S(t - d[sp]), _S(t), {"from": sp, "to": sp, "undock": True}))
            self.travel(f"{job.piece}.L{job.layer}.{who}_to_storage", job, who, sp, storage, t)
        elif prev_who is None or not v[("stay_in", j)]:
            if pk in plant.stations:
                und = aP - W(pk, storage) - d[pk]
                self.tasks.append(Task(f"{job.piece}.L{job.layer}.leave_park", job.piece, job.layer, "travel", None, who, _S(und), _S(und + d[pk]),
                                       {"from": pk, "to": pk, "undock": True}))
            self.travel(f"{job.piece}.L{job.layer}.from_park", job, who, pk, storage, aP - W(pk, storage))

    def job_visits(self, job, who: str) -> bool:
        """Pick-up, fills in the solved order, mixing, drop-off and hardening; True when
        the AGV stays docked at storage afterwards."""
        d, v, storage, mixer, st_t = self.d, self.v, self.storage, self.mixer, self.st_t
        j = job.idx
        aP, lP = v[(j, "P")]
        tid = f"{job.piece}.L{job.layer}"
        if v[("stay_in", j)]:
            self.station_task(f"{tid}.pickup", job, "pickup", storage, who, aP, lP, 0, ticks(st_t.get("pickup_docked", st_t["pickup"])), d[storage], {"stayed_docked": True})
        else:
            self.station_task(f"{tid}.pickup", job, "pickup", storage, who, aP, lP, d[storage], ticks(st_t["pickup"]), d[storage])
        fills = [(f, op, ml, k) for k, (f, op, ml) in enumerate(job.fills)]
        if len(fills) == 2 and not v[("order", j)]:
            fills = fills[::-1]
        here, t = storage, lP
        for f, op, ml, k in fills:
            t = self.travel(f"{tid}.to_{f}", job, who, here, f, t)
            af, lf = v[(j, f"F{k}")]
            self.station_task(f"{tid}.fill_{f}", job, "fill", f, who, af, lf, d[f], ticks(op), d[f], {"ml": ml})
            here, t = f, lf
        self.travel(f"{tid}.to_mixer", job, who, here, mixer, t)
        aM, lM = v[(j, "M")]
        self.station_task(f"{tid}.mix", job, "mix", mixer, who, aM, lM, d[mixer], ticks(sum(self.plant.stations[mixer].times.values())), d[mixer])
        self.travel(f"{tid}.to_storage", job, who, mixer, storage, lM)
        aD, lD = v[(j, "D")]
        stays = bool(v[("stay_out", j)])
        self.station_task(f"{tid}.store", job, "store", storage, who, aD, lD, d[storage], ticks(st_t["dropoff"]), 0 if stays else d[storage],
                          {"stays_docked": stays})
        h = v[("h", j)]
        self.tasks.append(Task(f"{tid}.harden", job.piece, job.layer, "harden", None, None, _S(h), _S(h + self.H), {}))
        return stays

    def after_job(self, job, who: str, role: str, pk: str) -> None:
        """From storage after the drop-off: a swap at a charger (the spare takes over), a
        charge and back to the park place, or straight to the park place (docking there)."""
        plant, d, storage = self.plant, self.d, self.storage
        j = job.idx
        tid = f"{job.piece}.L{job.layer}"
        t = self.v[(j, "D")][1]
        ex = self.exch_after.get(j)
        if ex is not None and ex.spare:
            # Swap: the low AGV goes to a free charger and stays there, charging.
            ch, xs = ex.charger, ticks(param(plant, "exchange_s"))
            t = self.travel(f"{tid}.to_charger", job, who, storage, ch, t)
            self.station_task(f"{tid}.exchange", job, "exchange", ch, who, t, t + d[ch] + xs, d[ch], xs, 0,
                              {"charging": True, "swap_with": ex.spare, "role": role})
            return
        if ex is not None:
            ch = ex.charger
            t = self.travel(f"{tid}.to_charger", job, who, storage, ch, t)
            e = t + 2 * d[ch] + ticks(param(plant, "exchange_s"))
            self.station_task(f"{tid}.exchange", job, "exchange", ch, who, t, e, d[ch], ticks(param(plant, "exchange_s")), d[ch])
            t = self.travel(f"{tid}.charger_to_park", job, who, ch, pk, e)
        else:
            t = self.travel(f"{tid}.to_park", job, who, storage, pk, t)
        if pk in plant.stations:
            self.tasks.append(Task(f"{tid}.dock_park", job.piece, job.layer, "travel", None, who, _S(t), _S(t + d[pk]),
                                   {"from": pk, "to": pk, "dock": True}))
