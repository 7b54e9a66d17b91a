"""The physical limit (planning/limit.py): its motion model checked by hand, and that it is
a lower bound on what the planner schedules."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pipeless.model.plant import Limits, load_plant
from pipeless.planning.fastest import fastest_s, leave_s, turn_s
from pipeless.planning.limit import FastestTravel, fastest_dock_s, firmware_dock_s, limit_plant, physical_limit
from pipeless.planning.plan import make_plan
from pipeless.planning.recipe import load_recipe
from pipeless.planning.travel import TravelModel
from pipeless.planning.view import planning_plant

RECIPES = Path(__file__).resolve().parents[3] / "examples" / "recipes"
LIM = Limits(speed_mm_s=200.0, accel_mm_s2=200.0, turn_rate_rad_s=math.radians(90))


def test_straight_drive_is_the_trapezoid():
    # 1 s up to 200 mm/s over 100 mm, 800 mm at 200 mm/s (4 s), 1 s down: 6 s.
    assert fastest_s([(0, 0), (1000, 0)], 0.0, 0.0, LIM) == pytest.approx(6.0, abs=0.01)


def test_a_corner_is_driven_as_an_arc_without_stopping():
    # Two 1000 mm legs at 90°: the widest tangent arc has R = 1000 mm (a quarter circle,
    # 1570.8 mm); on it 200 mm/s is within ω·R (1571 mm/s) and √(a·R) (447 mm/s), so the
    # whole path is a 1570.8 mm trapezoid: 1 + (1570.8 − 200) / 200 + 1 = 8.854 s, against
    # 6 + 1.5 + 6 = 13.5 s for drive, turn in place (90°: 0.5 + 0.5 + 0.5 s), drive.
    t = fastest_s([(0, 0), (1000, 0), (1000, 1000)], 0.0, math.pi / 2, LIM)
    assert t == pytest.approx(1 + (1000 * math.pi / 2 - 200) / 200 + 1, abs=0.02)
    assert turn_s(math.pi / 2, LIM) == pytest.approx(1.5)


def test_a_tight_corner_is_limited_by_the_spill_limit_sideways():
    # 150 mm legs at 90°: a quarter circle of R = 150 mm (235.6 mm long); its cap is
    # √(a·R) = √(200 · 150) = 173.2 mm/s (below ω·R = 235.6 and the speed limit). From rest
    # to 173.2 mm/s takes 0.866 s over 75 mm, as does stopping: 85.6 mm at 173.2 mm/s
    # (0.494 s) between them, 2.226 s in all.
    t = fastest_s([(0, 0), (150, 0), (150, 150)], 0.0, math.pi / 2, LIM)
    assert t == pytest.approx(2 * 0.866 + (235.62 - 150) / 173.2, abs=0.01)
    # 50 mm legs: the turn-rate limit binds instead (ω·R = 78.5 mm/s < √(a·R) = 100 mm/s):
    # the 78.5 mm arc at 78.5 mm/s is 1 s, plus 0.39 s for the ramps.
    t = fastest_s([(0, 0), (50, 0), (50, 50)], 0.0, math.pi / 2, LIM)
    assert t == pytest.approx(1.0 + 78.54 / 200, abs=0.01)


def test_reversing_is_a_stop_and_a_half_turn_and_backwards_start_saves_the_turn():
    there_and_back = fastest_s([(0, 0), (1000, 0), (0, 0)], 0.0, math.pi, LIM)
    assert there_and_back == pytest.approx(6 + turn_s(math.pi, LIM) + 6, abs=0.02)
    # facing away from the goal: driving backwards is as fast as driving forwards
    assert fastest_s([(0, 0), (1000, 0)], math.pi, math.pi, LIM) == pytest.approx(6.0, abs=0.01)


def test_leaving_a_footprint_from_rest():
    # 1 s to 200 mm/s (100 mm), then 230 mm at 200 mm/s
    assert leave_s(330.0, LIM) == pytest.approx(2.15)
    assert leave_s(50.0, LIM) == pytest.approx(math.sqrt(2 * 50 / 200))


def test_fastest_transits_are_never_slower_than_the_planned_ones():
    view = planning_plant(load_plant())
    fast, planned = FastestTravel(limit_plant(view)), TravelModel(view)
    places = list(view.stations) + [f"park:{a.name}" for a in view.agvs]
    for a in places:
        for b in places:
            if a != b:
                f, p = fast.nominal_s(a, b), planned.nominal_s(a, b)
                assert 0 < f <= p + 1e-3, (a, b, f, p)  # 1 ms: the profile's 5 mm steps
                assert fast.window(a, b) <= 10 * f + 1e-6  # rounded down to whole seconds


@pytest.mark.parametrize("name", ["small.yaml", "bench-duo.yaml"])
def test_the_limit_bounds_the_plan(name):
    plant = load_plant()
    recipe = load_recipe(RECIPES / name, plant)
    view = planning_plant(plant)
    lim = physical_limit(recipe, view, time_limit_s=5.0)
    plan = make_plan(recipe, view, time_limit_s=5.0)
    assert lim.kind in ("optimum", "bound")
    assert lim.limit_s <= lim.best_s
    # the hardening of every layer alone takes this long: the limit is not trivially low
    layers = sum(len(p.layers) for p in recipe.pieces)
    per_piece = max(len(p.layers) for p in recipe.pieces) * plant.hardening_s
    assert per_piece < lim.limit_s <= plan.schedule.makespan, (layers, lim, plan.schedule.makespan)


def test_docking_bounds_follow_the_firmware_and_the_undock_at_the_speed_limit():
    # The firmware's DOCK from rest over a 450 mm lane at 100 mm/s: from its 20 mm/s start up
    # to 100 mm/s at 200 mm/s² (0.4 s over 24 mm), then 426 mm at 100 mm/s: 4.66 s; docking
    # adds the 300 mm mouth straight rest to rest (1 + 0.5 + 1 = 2.5 s): 7.16 s.
    assert firmware_dock_s(450.0, 100.0, 200.0) == pytest.approx(0.4 + 426 / 100)
    assert firmware_dock_s(10.0, 100.0, 200.0) == pytest.approx((math.sqrt(400 + 4000) - 20) / 200)
    # Undocking: 750 mm straight back at the limits, 1 + 2.75 + 1 = 4.75 s.
    view = planning_plant(load_plant())
    assert fastest_dock_s(view, "dock") == pytest.approx(2.5 + 0.4 + 4.26)
    assert fastest_dock_s(view, "undock") == pytest.approx(4.75)
    # The scheduler has one time for both: the shorter, rounded down (4 s); the other 3 s
    # of every dock go to the operation after it, never to the pick-up of an AGV that
    # stayed docked.
    lp = limit_plant(view)
    assert lp.planning["dock_s"] == 4.0
    st = lp.stations
    assert st["storage"].times["pickup"] == view.stations["storage"].times["pickup"] + 3
    assert st["storage"].times["dropoff"] == view.stations["storage"].times["dropoff"] + 3
    assert st["storage"].times["pickup_docked"] == view.stations["storage"].times["pickup_docked"]
    assert st["mixer"].times["mix"] == view.stations["mixer"].times["mix"] + 3
    assert st["fill_by"].times["settle"] == view.stations["fill_by"].times.get("settle", 0) + 3


def test_the_limit_from_the_plants_state_bounds_that_plan():
    """A resume (or a spare put away in a lane the recipe needs) has a limit too: the same
    get-out sequence and remaining steps of the layer under way at the fastest drive, then
    the recipe from the homes; it lies between the get-out part and the plan."""
    from dataclasses import replace

    from pipeless.model.plant import Pose
    from pipeless.planning.start_state import Carried

    plant = load_plant()
    mx = plant.stations["mixer"].approach.offset(-700)
    plant = replace(plant, agvs=[replace(a, start=Pose(mx.x, mx.y, mx.theta)) if a.name == "agv1" else
                                 replace(a, start_docked="fill_rb") if a.name == "agv2" else a for a in plant.agvs])
    recipe = load_recipe(RECIPES / "small.yaml", plant)
    view = planning_plant(plant)
    carried = {"agv1": Carried("other", 0, False, ())}  # filled, on its way to the mixer
    lim = physical_limit(recipe, view, time_limit_s=3.0, from_state=True, carried=carried)
    plan = make_plan(recipe, view, time_limit_s=3.0, from_state=True, carried=carried)
    assert lim.kind == "from_state" and lim.to_dict()["get_out_s"] == lim.get_out_s
    assert lim.get_out_s > 0 and lim.get_out_s + 2 * plant.hardening_s < lim.limit_s <= plan.schedule.makespan
    # A plant whose spare is docked where the recipe works is planned from its state: so is its limit.
    assert physical_limit(recipe, view, time_limit_s=3.0).kind == "from_state"
