"""Router, plan JSON and the independent checker."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest

from pipeless.planning.check import check
from pipeless.planning.plan import Plan, make_plan
from pipeless.model.plant import load_plant
from pipeless.planning.recipe import load_recipe
from pipeless.planning.route import Dependency, Routes
from pipeless.planning.view import MOUTH_MM, planning_view

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def plant():
    return load_plant()


@pytest.fixture(scope="module")
def plan(plant):
    rec = load_recipe(ROOT / "examples/recipes/demo.yaml", plant)
    return make_plan(rec, plant, time_limit_s=5, view=True)  # what `pipeless run` plans


def test_demo_plan_is_collision_free_and_robust(plan, plant):
    assert not plan.routes.failures
    res = check(plan.routes, plant, trials=2)
    assert res.ok, res.violations
    assert res.min_separation_mm >= plant.limits.footprint_mm + plant.limits.safety_margin_mm
    assert res.acyclic and res.dependencies > 0 and res.robust_trials == 2
    assert res.max_speed_mm_s <= plant.limits.speed_mm_s * 1.02 + 1


def test_moves_run_between_approach_poses_and_enter_lanes_straight(plan, plant):
    # Plans are made on the planning view: moves end on each lane's mouth (MOUTH_MM outside
    # the real approach pose, facing into the lane), from where the executor drives the
    # straight lane entry onto the real approach pose.
    view = planning_view(plant)
    assert MOUTH_MM >= 150
    approaches = {(round(s.approach.x), round(s.approach.y)): s for s in view.stations.values()}
    for name, r in plan.routes.agvs.items():
        legs = r.legs
        for a, b in zip(legs, legs[1:]):
            assert b.waypoints[0][3] >= a.waypoints[-1][3] - 1e-9
            assert math.hypot(b.waypoints[0][0] - a.waypoints[-1][0], b.waypoints[0][1] - a.waypoints[-1][1]) < 1e-6
        for leg in legs:
            if leg.kind == "dock":
                st = view.stations[leg.station]
                assert leg.waypoints[0][:2] == pytest.approx([st.approach.x, st.approach.y], abs=0.01)
                assert leg.waypoints[-1][:2] == pytest.approx([st.docked_pose.x, st.docked_pose.y], abs=0.01)
                assert st.docked_pose.x == pytest.approx(plant.stations[leg.station].docked_pose.x)
            if leg.kind == "move" and leg.station in view.stations:
                st = view.stations[leg.station]
                end = leg.waypoints[-1]
                assert (round(end[0]), round(end[1])) in approaches
                assert math.cos(end[2] - st.approach.theta) > 0.9999  # facing into the lane
            for w in leg.waypoints:
                assert abs(w[4]) <= plant.limits.speed_mm_s + 1e-6


def test_raw_plant_routes_enter_lanes_straight(plant):
    """Routed on the raw plant (no mouth), the last PRE_APPROACH_MM run along the lane axis."""
    from pipeless.planning.route import route
    from pipeless.planning.schedule import schedule

    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    routes = route(schedule(rec, plant, time_limit_s=3), plant)
    n = 0
    for r in routes.agvs.values():
        for leg in r.legs:
            if leg.kind == "move" and leg.station in plant.stations:
                st = plant.stations[leg.station]
                end = leg.waypoints[-1]
                assert math.hypot(end[0] - st.approach.x, end[1] - st.approach.y) < 0.01
                for w in leg.waypoints[::-1]:
                    if math.hypot(w[0] - end[0], w[1] - end[1]) > 150:
                        break
                    assert math.cos(w[2] - st.approach.theta) > 0.9999
                n += 1
    assert n > 0


def test_rotations_take_time(plan, plant):
    turns = [w for r in plan.routes.agvs.values() for l in r.legs for w in l.waypoints if abs(w[5]) > 1e-6]
    assert turns, "the AGVs turn in place with a finite turn rate"
    assert max(abs(w[5]) for w in turns) <= plant.limits.turn_rate_rad_s + 1e-4


def test_plan_json_round_trip(plan):
    again = Plan.from_json(plan.to_json())
    assert again.schedule.makespan == plan.schedule.makespan
    assert again.routes.agvs.keys() == plan.routes.agvs.keys()
    a, b = plan.routes.agvs["agv1"].legs, again.routes.agvs["agv1"].legs
    assert [l.waypoints for l in a] == [l.waypoints for l in b]
    assert [l.deps for l in a] == [l.deps for l in b]


def _copy(routes: Routes) -> Routes:
    return Routes.from_dict(copy.deepcopy(routes.to_dict()))


def test_checker_finds_a_collision(plan, plant):
    r = _copy(plan.routes)
    # Put agv2's first move on top of where agv1 is at that time.
    leg2 = next(l for l in r.agvs["agv2"].legs if l.kind == "move")
    t = leg2.waypoints[len(leg2.waypoints) // 2][3]
    res0 = check(r, plant, trials=0)
    assert res0.ok
    a1 = r.agvs["agv1"]
    pts = [(w[3], w[0], w[1]) for l in a1.legs for w in l.waypoints]
    before = [p for p in pts if p[0] <= t]
    x, y = (before[-1][1], before[-1][2]) if before else (a1.start[0], a1.start[1])
    for w in leg2.waypoints:
        if abs(w[3] - t) < 1e-9:
            w[0], w[1] = x + 100.0, y
    res = check(r, plant, trials=0)
    assert not res.ok and res.min_separation_mm < 200


def test_checker_finds_a_cycle_and_a_bad_dependency(plan, plant):
    r = _copy(plan.routes)
    l1 = next(l for l in r.agvs["agv1"].legs if l.kind == "move")
    l2 = next(l for l in r.agvs["agv2"].legs if l.kind == "move")
    l1.deps.append(Dependency(0, "agv2", l2.index, len(l2.waypoints) - 1))
    l2.deps.append(Dependency(0, "agv1", l1.index, len(l1.waypoints) - 1))
    res = check(r, plant, trials=1)
    assert not res.acyclic and not res.ok


def test_dropping_dependencies_breaks_delay_robustness(plan, plant):
    r = _copy(plan.routes)
    for route in r.agvs.values():
        for leg in route.legs:
            leg.deps = []
    res = check(r, plant, trials=6, seed=3)
    assert any("delay test" in v for v in res.violations)


def test_demo_plan_drives_corners_on_arcs(plan, plant):
    lim = plant.limits
    moves = [l for r in plan.routes.agvs.values() for l in r.legs if l.kind == "move"]
    curved = [l for l in moves if any(w[4] > 50.0 and abs(w[5]) > 0.05 for w in l.waypoints)]
    assert len(curved) >= len(moves) // 3, f"{len(curved)} of {len(moves)} moves turn while driving"
    for leg in curved:
        w = [wp for wp in leg.waypoints if wp[4] > 1.0]
        assert max(wp[4] * abs(wp[5]) for wp in w) <= lim.accel_mm_s2 + 1.0  # sideways: spill limit
