"""An analytic lower bound on the scheduler's makespan, added to the CP model as a
redundant constraint (CP-SAT's own LP relaxation of the circuits and no-overlaps is weak
here, so without it the reported gap mostly measures the bound, not the schedule).

The argument, for the set U of AGVs that do at least one job (all in steps):
* every job keeps its AGV busy from pick-up arrival to the drop-off's end of work (`h`,
  when hardening starts) for at least its `min_busy` (fastest fill order, docked pick-up);
  an AGV's next job starts no earlier than it left storage after the previous one, and
  a trip home later unless it stayed docked there (see the storage bound below);
* an AGV's *first* pick-up cannot be a docked one, so it costs `first_extra` more;
* the first pick-ups of the AGVs are visits to the one storage dock, which never overlap
  and each blocks it for at least `start_block`, and none starts before that AGV's
  release (its fixed legs from the start pose): by the classic single-machine argument
  (equal lengths, release dates) their start times sum to at least what the
  earliest-release-first order gives;
* likewise the AGVs' last drop-offs are disjoint storage visits of at least `end_block`,
  so their `h` are pairwise at least `end_block` apart: the largest is at least the mean
  plus end_block · (|U| − 1) / 2;
* the makespan is at least the largest `h` plus the hardening time.
Summing over U: makespan ≥ H + (Σ starts + |U|·first_extra + Σ min_busy + Σ trips home) / |U|
+ end_block · (|U| − 1) / 2. Any |U| is possible (an AGV may stay unused), so the bound
is the minimum over |U|; for a given |U| the AGVs with the earliest releases are the worst
case (the start sum only grows with the releases).

A storage bound, taken together with the AGV bound: every job visits the one storage dock
twice (pick-up, drop-off), each visit holding it for at least its length plus the hand-over
margin, except where the AGV *stays* docked between a drop-off and its next pick-up (then the
two visits lose an undock, a dock, a margin and the slower pick-up: `stay_saving`). Each stay
joins two jobs of one AGV, so with |U| working AGVs there are at most n − |U| stays, and
every job move of an AGV that is not a stay is a trip home (at least the shortest round
trip; a battery exchange's legs count as free). The storage visits start no earlier than
the earliest release and never overlap; the last to start is a drop-off that is no stay
(its stay partner would start later), and after it starts its job still needs to dock,
drop and harden (`after_last`). So makespan ≥ first release + n·(pick-up + drop-off) −
stays·stay_saving − drop-off + after_last. For each |U| and each number of stays the
larger of the two bounds holds; the bound is the least of those over all choices.

A bound per station (station_bound), the classic one-machine relaxation with heads and
tails: every job that visits the station (the mixer: all of them) holds it for at least
its visit, and consecutive visits are at least the hand-over margin apart; a job's visit
cannot begin before the earliest it can get there (`head`: the piece's earlier layers,
each at least its least busy time and its hardening, then this layer's way there), and
after its visit begins it still needs at least its `tail` (the rest of the layer, its
hardening and the piece's later layers). For any subset of the jobs, the first of their
visits begins no earlier than their least head and the last one's job still needs its
tail: makespan ≥ min head + Σ visits + (visits − 1) · margin + min (tail − visit) over the
subset; the subsets that matter are the jobs with at least a given head, cut off at a
given tail. The mixer is the plant's bottleneck on recipes with many layers, which the AGV
bound does not see; the heads and tails see a piece with many layers.
"""

from __future__ import annotations

from dataclasses import dataclass


def erd_start_sum(releases: list[int], block: int) -> int:
    """Least possible sum of the start times of unit jobs of length `block` on one machine
    with the given release times (earliest release first is optimal for equal lengths)."""
    total, t = 0, None
    for r in sorted(releases):
        t = r if t is None else max(r, t + block)
        total += t
    return total


def agv_load_bound(releases: list[int], min_busy_total: int, first_extra: int,
                   start_block: int, end_block: int, hardening: int) -> int:
    """The AGV bound of the module docstring alone (every job after the first of an AGV
    may be a stay); `releases` has one entry per AGV."""
    return agv_storage_bound(releases, 0, min_busy_total, first_extra, start_block, end_block, hardening)


def _agv_term(rs: list[int], k: int, min_busy_total: int, first_extra: int, start_block: int,
              end_block: int, hardening: int, homes: int) -> int:
    """The AGV bound for exactly k working AGVs (the k earliest releases) whose trips home
    between jobs add up to `homes` steps."""
    num = 2 * (erd_start_sum(rs[:k], start_block) + k * first_extra + min_busy_total + homes) + end_block * k * (k - 1)
    return hardening + -(-num // (2 * k))


@dataclass(frozen=True)
class StorageVisits:
    """The least storage occupancy of a job's two visits (each with its hand-over margin)
    when the AGV comes from outside and leaves again, what one stay (drop-off, then the
    next pick-up without undocking in between) saves of the two visits it joins, and the
    least time from the start of the last drop-off to the end of the makespan."""
    pickup: int
    dropoff: int
    stay_saving: int
    after_last: int


def storage_term(first: int, n_jobs: int, stays: int, sv: StorageVisits) -> int:
    """The storage bound of the module docstring for `stays` stays."""
    return first + n_jobs * (sv.pickup + sv.dropoff) - stays * sv.stay_saving - sv.dropoff + sv.after_last


def agv_storage_bound(releases: list[int], n_jobs: int, min_busy_total: int, first_extra: int,
                      start_block: int, end_block: int, hardening: int, home: int = 0,
                      free_moves: int = 0, storage: StorageVisits | None = None) -> int:
    """The AGV bound and (with `storage`) the storage bound of the module docstring, taken
    together: for every number k of working AGVs and s of stays (s ≤ n_jobs − k), the larger
    of the two, and of those the least. `home`: the least round trip between two jobs of
    one AGV that is not a stay; `free_moves`: how many of those moves cost nothing (a
    battery exchange's own legs replace the trip)."""
    rs = sorted(releases)
    best = None
    for k in range(1, len(rs) + 1):
        moves = max(0, n_jobs - k)
        for s in range(moves + 1) if storage is not None or home else (moves,):
            homes = home * max(0, moves - s - free_moves)
            val = _agv_term(rs, k, min_busy_total, first_extra, start_block, end_block, hardening, homes)
            if storage is not None:
                val = max(val, storage_term(rs[0], n_jobs, s, storage))
            best = val if best is None or val < best else best
    return best if best is not None else hardening


def station_bound(heads: list[int], visits: list[int], tails: list[int], margin: int) -> int:
    """The one-machine bound of the module docstring, for the jobs that visit a station:
    their earliest arrival (`heads`), least holding time (`visits`), least time from the
    visit's start to the end of the makespan (`tails`, counted from the visit's start, so
    they include the visit itself); `margin` between consecutive visits. The best over the
    subsets that matter: for a least head, the jobs with at least that head, taken in
    decreasing order of what they need after their visit."""
    if not visits:
        return 0
    jobs = sorted(zip(heads, visits, (t - v for t, v in zip(tails, visits))), key=lambda x: -x[2])
    best = 0
    for h0 in sorted(set(heads)):
        total, count = 0, 0
        for h, v, after in jobs:
            if h < h0:
                continue
            total += v
            count += 1
            best = max(best, h0 + total + margin * (count - 1) + after)
    return best
