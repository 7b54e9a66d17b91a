"""Planned battery exchanges (Garza et al., Advanced AGV Drive Control in a Pipeless Plant, group
project report, TU Dortmund, April 2015, chapter 6): a charged spare swaps in
for a low AGV at storage and takes over its remaining jobs; with no spare, the low AGV
makes a trip to a charger. Both are deterministic and keep the schedule's rules."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from pipeless.model.plant import load_plant
from pipeless.planning.recipe import Layer, Piece, Recipe, load_recipe
from pipeless.planning.route import route
from pipeless.planning.schedule import schedule
from pipeless.planning.check import check

ROOT = Path(__file__).resolve().parents[3]
THREE = Recipe("r", [Piece("p", (Layer({"yellow": 50.0}), Layer({"red": 50.0}), Layer({"blue": 50.0})))])


def _low(plant, pct=31.0, drop_spare=False):
    agvs = [replace(a, battery_pct=pct) if a.name == "agv1" else a for a in plant.agvs]
    if drop_spare:
        agvs = [a for a in agvs if not a.spare]
    return replace(plant, agvs=agvs)


@pytest.fixture(scope="module")
def plant():
    return load_plant()


@pytest.fixture(scope="module")
def swapped(plant):
    p = _low(plant)
    return p, schedule(THREE, p, time_limit_s=5, agvs=["agv1"])


def test_spare_swaps_in_and_takes_over_the_remaining_jobs(swapped):
    p, sched = swapped
    ex = [t for t in sched.tasks if t.kind == "exchange"]
    assert len(ex) == 1
    ex = ex[0]
    assert ex.agv == "agv1" and ex.detail["swap_with"] == "agv4" and ex.detail["charging"]
    # The low AGV ends docked at a charger the spare did not start at.
    assert ex.station in {s.name for s in p.of_type("charging")} and ex.station != p.agv("agv4").start_docked
    assert ex.detail["undock_s"] == 0
    assert sched.of_agv("agv1")[-1] is ex
    # Its drop-off came first; every later layer is the spare's, from its first undocking.
    store = max((t for t in sched.tasks if t.kind == "store" and t.agv == "agv1"), key=lambda t: t.end)
    assert store.end <= ex.start
    later = [t for t in sched.tasks if t.agv and t.start >= store.end and t.agv != "agv1"]
    assert later and {t.agv for t in later} == {"agv4"}
    first = sched.of_agv("agv4")[0]
    assert first.kind == "travel" and first.detail.get("undock") and first.detail["from"] == p.agv("agv4").start_docked
    assert [t.piece for t in sched.tasks if t.kind == "pickup" and t.agv == "agv4"] == ["p", "p"]
    assert "agv4" in sched.agvs
    # The spare picks up as soon as storage is handed over or the layer has hardened.
    pick = next(t for t in sched.of_agv("agv4") if t.kind == "pickup")
    harden = next(t for t in sched.tasks if t.kind == "harden" and t.layer == 0)
    clear = float(p.planning.get("clear_s", 15.0))
    assert pick.start == pytest.approx(max(harden.end, store.end + clear))


def test_swap_is_faster_than_a_trip(plant, swapped):
    _, sched = swapped
    trip = schedule(THREE, _low(plant, drop_spare=True), time_limit_s=5, agvs=["agv1"])
    assert sched.makespan < trip.makespan


def test_without_a_spare_the_low_agv_makes_a_trip_to_a_charger(plant):
    p = _low(plant, drop_spare=True)
    sched = schedule(THREE, p, time_limit_s=5, agvs=["agv1"])
    ex = [t for t in sched.tasks if t.kind == "exchange"]
    assert len(ex) == 1 and ex[0].agv == "agv1" and not ex[0].detail.get("charging")
    levels = dict(sched.battery["agv1"])
    assert levels[ex[0].end] == 100.0
    # It comes back and does the remaining layers itself (the others only get out of its way).
    assert all(t.agv == "agv1" for t in sched.tasks if t.agv and t.piece)
    assert {t.kind for t in sched.tasks if t.agv and t.agv != "agv1"} <= {"travel"}
    assert sched.agvs == ["agv1"]


def test_battery_levels_stay_above_zero_and_the_spare_waits_on_charge(swapped):
    p, sched = swapped
    assert set(sched.battery) == {"agv1", "agv4"}
    assert min(v for pts in sched.battery.values() for _, v in pts) > 0
    # The spare waited docked at its charger: no drain until it undocks.
    first_task = sched.of_agv("agv4")[0]
    assert sched.battery["agv4"][0][1] == p.agv("agv4").battery_pct
    assert sched.battery["agv4"][1][1] < p.agv("agv4").battery_pct
    drain_per_s = (p.battery_moving_ma / 3600.0) * 100.0 / p.battery_capacity_mah
    lost = p.agv("agv4").battery_pct - sched.battery["agv4"][1][1]
    assert lost == pytest.approx(drain_per_s * (first_task.end - first_task.start), abs=0.02)


def test_swap_is_deterministic_and_routes_collision_free():
    plant = load_plant(ROOT / "examples/plants/battery.yaml")
    rec = load_recipe(ROOT / "examples/recipes/battery-exchange.yaml", plant)
    a = schedule(rec, plant, time_limit_s=5)
    b = schedule(rec, plant, time_limit_s=5)
    da, db = a.to_dict(), b.to_dict()
    da.pop("solve_s"), db.pop("solve_s")
    assert da == db
    assert any(t.kind == "exchange" and t.detail.get("swap_with") == "agv4" for t in a.tasks)
    res = check(route(a, plant), plant)
    assert res.ok, res.violations[:3]
