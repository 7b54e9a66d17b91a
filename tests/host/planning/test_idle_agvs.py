"""Every AGV of the plant file is part of every plan: the ones the schedule gives no work
drive out of the way (routed and checked like any other move), the ones that may not be
moved stand, and every route goes around them."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pipeless.planning.check import check
from pipeless.planning.plan import make_plan
from pipeless.model.plant import PlantError, Pose, load_plant
from pipeless.planning.recipe import load_recipe
from pipeless.planning.schedule import ScheduleError, StayerBlocksStation, select_agvs
from pipeless.planning.view import planning_view

ROOT = Path(__file__).resolve().parents[3]


def _pose_at(route, t: float) -> tuple[float, float]:
    ts, xs, ys = [0.0], [route.start[0]], [route.start[1]]
    for leg in route.legs:
        for w in leg.waypoints:
            ts.append(w[3])
            xs.append(w[0])
            ys.append(w[1])
    return float(np.interp(t, ts, xs)), float(np.interp(t, ts, ys))


def _closest_to_transits(plan, idle: str) -> float:
    """The closest any working AGV's planned move comes to where `idle` is at that time."""
    idle_route = plan.routes.agvs[idle]
    best = math.inf
    for name, r in plan.routes.agvs.items():
        if name == idle:
            continue
        for leg in r.legs:
            if leg.kind != "move":
                continue
            for w in leg.waypoints:
                ix, iy = _pose_at(idle_route, w[3])
                best = min(best, math.hypot(w[0] - ix, w[1] - iy))
    return best


@pytest.mark.parametrize("k", [1, 2])
def test_unused_agvs_are_moved_out_of_the_way(k):
    plant = load_plant()
    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    plan = make_plan(rec, plant, time_limit_s=3, agvs=k, view=True)
    view = planning_view(plant)
    assert not plan.routes.failures
    res = check(plan.routes, view)
    assert res.ok, res.violations[:3]
    sep = plant.limits.footprint_mm + plant.limits.safety_margin_mm
    assert set(plan.routes.agvs) == {a.name for a in plant.agvs}
    for a in plant.agvs:
        if a.name in plan.schedule.agvs:
            continue
        r = plan.routes.agvs[a.name]
        if a.park is not None:
            # It drives to its park pose at the start and ends there.
            assert r.legs and r.legs[-1].kind == "move"
            end = r.legs[-1].waypoints[-1]
            assert math.hypot(end[0] - a.park.x, end[1] - a.park.y) < 1.0
        else:
            assert not r.legs  # the spare stays docked at its charger
        # No planned transit passes it closer than the separation.
        assert _closest_to_transits(plan, a.name) >= sep - 1.0


def test_an_unused_agv_left_in_the_way_is_caught():
    """Without its move out of the way, the AGV standing in front of storage is where the
    working AGV's transits pass: the router cannot time them, or the checker rejects it."""
    plant = load_plant()
    # agv2 stands 260 mm from the storage lane mouth and may not be moved.
    stuck = replace(plant, agvs=[replace(a, movable=False) if a.name == "agv2" else a for a in plant.agvs])
    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    plan = make_plan(rec, stuck, time_limit_s=2, agvs=1, view=True, retries=0)
    assert "agv2" not in plan.schedule.agvs and not plan.routes.agvs["agv2"].legs
    res = check(plan.routes, planning_view(stuck))
    assert plan.routes.failures or not res.ok


def test_an_agv_that_may_not_be_moved_stands_and_is_avoided():
    plant = load_plant()
    # Under repair in the north-east corner: nobody may move it, every route goes around it.
    agvs = [replace(a, movable=False, start=Pose(1300.0, 1700.0, 0.0), park=None) if a.name == "agv3" else a
            for a in plant.agvs]
    p = replace(plant, agvs=agvs)
    assert select_agvs(p, None) == ["agv1", "agv2"]
    assert select_agvs(p, 3) == ["agv1", "agv2", "agv4"]  # the spare joins; agv3 never does
    with pytest.raises(ScheduleError, match="may not be moved"):
        select_agvs(p, ["agv3"])
    with pytest.raises(ScheduleError, match="3 AGV"):
        select_agvs(p, 4)
    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    plan = make_plan(rec, p, time_limit_s=2, agvs=1, view=True)
    assert not plan.routes.failures and not plan.routes.agvs["agv3"].legs
    assert check(plan.routes, planning_view(p)).ok


def test_movable_flag_is_validated(tmp_path):
    text = (ROOT / "examples/plants/default.yaml").read_text()
    bad = text.replace('start_docked: charger1, spare: true}', 'start_docked: charger1, spare: true, movable: maybe}')
    f = tmp_path / "p.yaml"
    f.write_text(bad)
    with pytest.raises(PlantError, match=r"p\.yaml:\d+:\d+: movable must be true or false"):
        load_plant(f)


def test_an_agv_without_work_docked_where_the_recipe_works_gets_out_or_is_a_located_error(tmp_path):
    # A spare put away in the mixer's lane, as a stopped run may leave one: the plan starts
    # from that state, its first move takes it out of the lane to a free charger, checked
    # like every other move. One that may not be moved blocks the mixer for good: said before
    # solving, at the AGV's line of the plant file.
    text = (ROOT / "examples/plants/default.yaml").read_text()
    f = tmp_path / "p.yaml"
    f.write_text(text.replace("start_docked: charger1, spare: true}", "start_docked: mixer, spare: true}"))
    plant = load_plant(f)
    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    plan = make_plan(rec, plant, time_limit_s=2, view=True)
    assert not plan.routes.failures and check(plan.routes, planning_view(plant)).ok
    out = [t for t in plan.schedule.tasks if t.agv == "agv4"]
    assert out and out[0].detail.get("undock") and out[0].detail["from"] == "mixer"
    assert out[-1].detail.get("dock") and plant.stations[out[-1].detail["to"]].type == "charging"
    fixed = replace(plant, agvs=[replace(a, movable=False) if a.name == "agv4" else a for a in plant.agvs])
    line = next(i for i, s in enumerate(f.read_text().splitlines(), 1) if "name: agv4" in s)
    with pytest.raises(StayerBlocksStation, match=rf"p\.yaml:{line} \(agv4\): agv4 starts docked at 'mixer'.*may not be moved"):
        make_plan(rec, fixed, time_limit_s=2, view=True)
