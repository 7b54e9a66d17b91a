"""The scheduler's analytic lower bound (planning/schedule_bound.py) is valid: it never
exceeds an optimum proven without it, and its single-machine start-up argument is exact."""

from __future__ import annotations

import itertools
import random
from pathlib import Path

import pytest

from pipeless.model.plant import load_plant
from pipeless.planning.recipe import Layer, Piece, Recipe
from pipeless.planning.schedule import schedule
from pipeless.planning.schedule_bound import agv_load_bound, erd_start_sum

ROOT = Path(__file__).resolve().parents[3]


def _brute_start_sum(releases, block):
    best = None
    for perm in itertools.permutations(releases):
        t, total = None, 0
        for r in perm:
            t = r if t is None else max(r, t + block)
            total += t
        best = total if best is None else min(best, total)
    return best


def test_earliest_release_first_is_the_least_start_sum():
    rng = random.Random(5)
    for _ in range(200):
        rs = [rng.randint(0, 60) for _ in range(rng.randint(1, 4))]
        block = rng.randint(0, 40)
        assert erd_start_sum(rs, block) == _brute_start_sum(rs, block)


def test_bound_takes_the_cheapest_number_of_agvs():
    # One short job: using one AGV (the earliest) is cheaper than spreading over two.
    one = agv_load_bound([10], 100, 5, 30, 30, 60)
    assert one == 60 + 10 + 5 + 100
    assert agv_load_bound([10, 500], 100, 5, 30, 30, 60) == one
    # Much work: two AGVs share it, the second starts a storage visit later, the last
    # drop-offs are a storage visit apart.
    two = agv_load_bound([10, 10], 1000, 5, 30, 20, 60)
    assert two == 60 + -(-(2 * (10 + 40 + 2 * 5 + 1000) + 20 * 2) // 4)


@pytest.mark.parametrize("plant_file", ["default.yaml", "abstract-matrix.yaml"])
def test_bound_never_exceeds_an_optimum_proven_without_it(plant_file):
    plant = load_plant(ROOT / "examples/plants" / plant_file)
    cases = [
        (1, [["yellow"]]),
        (2, [["red"], ["blue", "yellow"]]),
        (2, [["yellow"], ["red"]], [["black"]]),
        (1, [["yellow"], ["red"], ["black"]]),
        (3, [["blue"], ["yellow"]], [["black"]]),
    ]
    for agvs, *pieces in cases:
        agvs = min(agvs, sum(a.movable for a in plant.agvs))
        rec = Recipe("b", [Piece(f"p{k}", tuple(Layer({c: 60.0 / len(cs) for c in cs}) for cs in layers))
                           for k, layers in enumerate(pieces)])
        free = schedule(rec, plant, time_limit_s=20, agvs=agvs, own_bound=False)
        withb = schedule(rec, plant, time_limit_s=20, agvs=agvs)
        assert free.proven_optimal and withb.proven_optimal, (plant_file, pieces)
        # An invalid (too high) bound would force a worse "optimum".
        assert withb.makespan == free.makespan
        assert withb.lower_bound <= free.makespan


def test_identical_pieces_start_in_recipe_order_without_losing_the_optimum(monkeypatch):
    import pipeless.planning.schedule as S

    plant = load_plant()
    same = (Layer({"yellow": 40.0}), Layer({"red": 40.0}))
    rec = Recipe("same", [Piece(f"p{k}", same) for k in range(3)])
    ordered = schedule(rec, plant, time_limit_s=20, agvs=2)
    firsts = [min(t.start for t in ordered.tasks if t.kind == "pickup" and t.piece == f"p{k}") for k in range(3)]
    assert firsts == sorted(firsts)
    monkeypatch.setattr(S, "_identical_pieces", lambda pieces, skip: [])
    free = schedule(rec, plant, time_limit_s=20, agvs=2)
    assert ordered.proven_optimal and free.proven_optimal
    assert ordered.makespan == free.makespan


def _brute_station_bound(heads, visits, tails, margin):
    best = 0
    for r in range(1, len(visits) + 1):
        for sub in itertools.combinations(range(len(visits)), r):
            best = max(best, min(heads[i] for i in sub) + sum(visits[i] for i in sub) + margin * (r - 1)
                       + min(tails[i] - visits[i] for i in sub))
    return best


def test_station_bound_is_the_one_machine_relaxation():
    from pipeless.planning.schedule_bound import station_bound

    # Three visits of 10, 20, 30 s, 5 s apart. All three: the earliest arrival 7 s, and after
    # the last visit starts its job needs at least (tail − visit) = 40 − 10 = 30 s more. The
    # two later ones alone give more: from 9 s, 50 s of visits, one margin, 60 s after.
    assert station_bound([7, 9, 12], [10, 20, 30], [40, 80, 90], 5) == 9 + 50 + 5 + 60
    assert station_bound([7], [10], [40], 5) == 7 + 40
    assert station_bound([], [], [], 5) == 0
    rng = random.Random(3)
    for _ in range(300):
        n = rng.randint(1, 6)
        vs = [rng.randint(1, 40) for _ in range(n)]
        hs = [rng.randint(0, 200) for _ in range(n)]
        ts = [v + rng.randint(0, 200) for v in vs]
        m = rng.randint(0, 20)
        assert station_bound(hs, vs, ts, m) == _brute_station_bound(hs, vs, ts, m)


def test_storage_bound_counts_the_stays_the_working_agvs_allow():
    from pipeless.planning.schedule_bound import StorageVisits, agv_storage_bound, storage_term

    sv = StorageVisits(pickup=49, dropoff=49, stay_saving=45, after_last=76)
    # 12 jobs, 8 stays: from 37 s, 12 pick-ups and drop-offs less 8 savings, all but the
    # last drop-off, then that one's docking, drop and hardening.
    assert storage_term(37, 12, 8, sv) == 37 + 12 * 98 - 8 * 45 - 49 + 76
    # Three jobs, two AGVs released at 0: the AGVs alone allow 160 (two AGVs share 300 s of
    # work, a storage visit apart). Storage visits of 100 s each (50 s saved per stay): one
    # AGV can stay twice (500 − 100 = 400, its own 300 s are less); two AGVs only once (450).
    big = StorageVisits(pickup=100, dropoff=100, stay_saving=50, after_last=0)
    assert agv_storage_bound([0, 0], 0, 300, 0, 10, 10, 0) == 160
    assert agv_storage_bound([0, 0], 3, 300, 0, 10, 10, 0, storage=big) == 400
    # One AGV with long jobs: every move between jobs a stay or a trip home; no storage.
    one = agv_storage_bound([10], 3, 300, 5, 49, 49, 60, home=50)
    assert one == 60 + 10 + 5 + 300
    # Every move between jobs that is no stay costs a trip home: with visits that leave
    # no room for fewer than two stays, that is what one AGV pays; more trips cost more.
    assert agv_storage_bound([10], 3, 300, 5, 49, 49, 60, home=50, storage=big) == max(one, storage_term(10, 3, 2, big))
    assert agv_storage_bound([10], 3, 300, 5, 49, 49, 60, home=500, storage=sv) == 60 + 10 + 5 + 300


@pytest.mark.parametrize("short_by", [0, 1])
def test_a_bound_that_meets_the_makespan_proves_it_optimal(monkeypatch, short_by):
    import pipeless.planning.schedule as S

    plant = load_plant()
    rec = Recipe("two", [Piece("p", (Layer({"yellow": 60.0}), Layer({"red": 60.0})))])
    solve = S._CpModel.solve

    def stopped_before_its_proof(self, *args, **kwargs):
        sol = solve(self, *args, **kwargs)
        sol.status = "FEASIBLE"  # as a solver that ran out of time has it
        sol.bound = sol.makespan - short_by
        return sol

    monkeypatch.setattr(S._CpModel, "solve", stopped_before_its_proof)
    sched = schedule(rec, plant, time_limit_s=5, agvs=1)
    assert sched.status == "FEASIBLE"
    assert sched.proven_optimal == (short_by == 0)
    assert (sched.gap == 0) == (short_by == 0)
