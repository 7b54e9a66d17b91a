"""The CP-SAT scheduler: its schedules obey the plant's rules, and it proves optimality on
small instances."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from pipeless.model.plant import load_plant
from pipeless.planning.recipe import Layer, Piece, Recipe, load_recipe
from pipeless.planning.schedule import ScheduleError, schedule

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def plant():
    return load_plant()


@pytest.fixture(scope="module")
def demo(plant):
    rec = load_recipe(ROOT / "examples/recipes/demo.yaml", plant)
    return rec, schedule(rec, plant, time_limit_s=8)


def _check_rules(sched, plant, rec):
    """Every rule of the model, checked on the output."""
    clear = float(plant.planning.get("clear_s", 15.0))
    by_station = {}
    for t in sched.tasks:
        assert t.end >= t.start - 1e-9, t
        if t.station:
            by_station.setdefault(t.station, []).append(t)
    for st, ts in by_station.items():
        ts.sort(key=lambda t: t.start)
        for a, b in zip(ts, ts[1:]):
            same_agv_stays = a.agv == b.agv and a.detail.get("stays_docked")
            gap = 0.0 if same_agv_stays else clear
            assert b.start >= a.end + gap - 1e-6, (st, a, b)
    for agv in sched.agvs:
        ts = sched.of_agv(agv)
        for a, b in zip(ts, ts[1:]):
            assert b.start >= a.end - 1e-6, (a, b)
    harden = {(t.piece, t.layer): t for t in sched.tasks if t.kind == "harden"}
    for piece in rec.pieces:
        for li, layer in enumerate(piece.layers):
            tasks = [t for t in sched.tasks if t.piece == piece.name and t.layer == li]
            kinds = [t.kind for t in sorted(tasks, key=lambda t: t.start) if t.kind != "travel"]
            assert kinds[0] == "pickup" and kinds[-2:] in (["store", "harden"], ["harden", "store"])
            assert "mix" in kinds
            fills = {t.station for t in tasks if t.kind == "fill"}
            needed = {s.name for s in plant.of_type("filling") if set(s.colours) & set(layer.colours)}
            assert fills == needed
            agvs = {t.agv for t in tasks if t.agv}
            assert len(agvs) == 1, "an AGV stays with its vessel for the whole layer"
            mix = next(t for t in tasks if t.kind == "mix")
            assert all(f.end <= mix.start for f in tasks if f.kind == "fill")
            if li:
                pick = next(t for t in tasks if t.kind == "pickup")
                assert pick.start >= harden[(piece.name, li - 1)].end - 1e-6
    assert sched.makespan == pytest.approx(max(t.end for t in harden.values()))


def test_demo_schedule_obeys_the_rules(demo, plant):
    rec, sched = demo
    _check_rules(sched, plant, rec)
    assert sched.lower_bound <= sched.makespan + 1e-6
    assert 0 <= sched.gap <= 1


def test_small_instance_is_proven_optimal(plant):
    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    sched = schedule(rec, plant, time_limit_s=5, agvs=2)
    assert sched.proven_optimal and sched.gap == 0
    _check_rules(sched, plant, rec)


def test_two_colour_layer_visits_both_filling_stations(plant):
    rec = Recipe("two", [Piece("p", (Layer({"red": 30.0, "black": 30.0}),))])
    sched = schedule(rec, plant, time_limit_s=3, agvs=1)
    fills = [t for t in sched.tasks if t.kind == "fill"]
    assert {t.station for t in fills} == {"fill_rb", "fill_by"}
    assert all(t.detail["ml"] == 30.0 for t in fills)


def test_staying_docked_at_storage_makes_the_next_pickup_faster(demo):
    _, sched = demo
    picks = [t for t in sched.tasks if t.kind == "pickup"]
    for t in picks:
        if t.detail.get("stayed_docked"):
            assert t.detail["dock_s"] == 0 and t.detail["op_s"] == 4.0
        else:
            assert t.detail["dock_s"] > 0 and t.detail["op_s"] == 8.0


def test_more_agvs_never_hurt(plant):
    rec = Recipe("r", [Piece(f"p{k}", (Layer({"yellow": 50.0}), Layer({"blue": 50.0}))) for k in range(3)])
    one = schedule(rec, plant, time_limit_s=5, agvs=1)
    three = schedule(rec, plant, time_limit_s=5, agvs=3)
    assert three.makespan <= one.makespan + 1e-6


def test_low_battery_plans_an_exchange_after_a_drop_off(plant):
    """(The swap with a spare and the trip to a charger: test_schedule_battery.py.)"""
    agvs = [replace(a, battery_pct=31.0) if a.name == "agv1" else a for a in plant.agvs]
    p = replace(plant, agvs=agvs)
    rec = Recipe("r", [Piece("p", (Layer({"yellow": 50.0}), Layer({"red": 50.0}), Layer({"blue": 50.0})))])
    sched = schedule(rec, p, time_limit_s=5, agvs=["agv1"])
    ex = [t for t in sched.tasks if t.kind == "exchange"]
    assert len(ex) == 1 and ex[0].station in {s.name for s in p.of_type("charging")} and ex[0].agv == "agv1"
    # Only after a drop-off at storage (no vessel aboard).
    store = max((t for t in sched.tasks if t.kind == "store" and t.end <= ex[0].start), key=lambda t: t.end)
    assert store.agv == "agv1"
    assert min(v for _, v in sched.battery["agv1"]) > 0


def test_travel_time_matrix_is_used_exactly():
    plant = load_plant(ROOT / "examples/plants/abstract-matrix.yaml")
    rec = Recipe("r", [Piece("p", (Layer({"red": 100.0}),))])
    sched = schedule(rec, plant, time_limit_s=5, agvs=1)
    trav = {(t.detail["from"], t.detail["to"]): t.end - t.start for t in sched.tasks if t.kind == "travel"}
    assert trav[("storage", "fill_rb")] == pytest.approx(3.0)
    assert trav[("fill_rb", "mixer")] == pytest.approx(3.0)
    assert trav[("mixer", "storage")] == pytest.approx(4.0)
    # pickup 2 + fill 1 + 3 + mix 6 + store 2, travel 1 + 3 + 3 + 4, hardening 10:
    assert sched.makespan == pytest.approx(1 + 2 + 3 + 4 + 3 + 6 + 4 + 2 + 10)
    assert sched.proven_optimal


def test_bad_agv_selection_is_an_error(plant):
    rec = Recipe("r", [Piece("p", (Layer({"red": 10.0}),))])
    with pytest.raises(ScheduleError):
        schedule(rec, plant, agvs=9)


def test_a_search_ended_by_the_wall_clock_cap_says_so(monkeypatch):
    """On a busy machine CP-SAT's wall-clock cap can end the search before its deterministic
    budget; the schedule then says so (the gap depends on the load), and a search that used
    its budget or proved its optimum says nothing."""
    import pipeless.planning.schedule as S

    plant = load_plant()
    pieces = [["black", "black", "black"], ["black"], ["yellow", "yellow"], ["black", "red"],
              ["black", "red", "red", "yellow"]]
    rec = Recipe("busy", [Piece(f"p{k}", tuple(Layer({c: 60.0}) for c in cs)) for k, cs in enumerate(pieces)])
    layers = rec.pieces[0].layers
    # A cap far too short to prove this recipe (an idle machine proves it in about 1 s of wall
    # time, so a cap of 1 s sometimes let it finish) and its analytic bound is below the optimum.
    monkeypatch.setattr(S, "WALL_CAP_FACTOR", 0.0)
    monkeypatch.setattr(S, "WALL_CAP_EXTRA_S", 0.3)
    capped = S.schedule(rec, plant, time_limit_s=60, agvs=4)
    assert capped.solver_capped and not capped.proven_optimal
    assert any("wall-clock cap (0.3 s) before its deterministic budget of 60 s" in w for w in capped.warnings)
    monkeypatch.setattr(S, "WALL_CAP_EXTRA_S", 60.0)
    # Ended by its (small) deterministic budget, not proven: not capped.
    short = S.schedule(rec, plant, time_limit_s=0.02, agvs=4)
    assert not short.proven_optimal and not short.solver_capped and not short.warnings
    small = S.schedule(Recipe("one", [Piece("p", layers[:1])]), plant, time_limit_s=5, agvs=1)
    assert small.proven_optimal and not small.solver_capped and not small.warnings
