"""Planning from the plant's real state: AGVs docked in lanes, part-way down a lane, beside
a tape, at a charger; the plan first gets them out of the way, routed and checked."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from pipeless.planning.check import check
from pipeless.planning.plan import make_plan
from pipeless.model.plant import Pose, load_plant
from pipeless.planning.recipe import load_recipe
from pipeless.planning.roadmap import Roadmap
from pipeless.planning.start_state import lane_depth, start_from_state
from pipeless.planning.view import planning_plant, planning_view

ROOT = Path(__file__).resolve().parents[3]


def _scattered(plant):
    """agv1 half-way down the mixer lane, agv2 docked at storage, agv3 beside fill_by's tape,
    the spare docked at its charger."""
    mx, fb = plant.stations["mixer"].approach, plant.stations["fill_by"].approach
    half, side = mx.offset(200), fb.offset(-50, 260)
    moved = {"agv1": dict(start=Pose(half.x, half.y, mx.theta), start_docked=None),
             "agv2": dict(start_docked="storage"),
             "agv3": dict(start=Pose(side.x, side.y, 0.3), start_docked=None)}
    return replace(plant, agvs=[replace(a, **moved.get(a.name, {})) for a in plant.agvs])


def test_get_out_moves_come_first_and_the_plan_checks():
    plant = _scattered(load_plant())
    view = planning_plant(plant)
    start = start_from_state(view)
    # agv1 counts as docked in the mixer lane, agv2 in storage; the spare stays on its charger.
    assert start.route.agv("agv1").start_docked == "mixer" and start.route.agv("agv2").start_docked == "storage"
    assert {t.agv for t in start.tasks} == {"agv1", "agv2", "agv3"}
    undocks = {t.agv: t for t in start.tasks if t.detail.get("undock")}
    assert set(undocks) == {"agv1", "agv2"}
    # The one out on the floor leaves first; the ones in lanes back out after it has gone.
    free = next(t for t in start.tasks if t.agv == "agv3")
    assert min(t.start for t in undocks.values()) >= free.end
    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    plan = make_plan(rec, view, time_limit_s=2, from_state=True)
    assert not plan.routes.failures
    res = check(plan.routes, view)
    assert res.ok, res.violations[:3]
    # The recipe's first task starts after the last get-out move.
    first_job = min(t.start for t in plan.schedule.tasks if t.piece is not None)
    assert first_job >= max(t.end for t in start.tasks)
    # Every AGV that got out ends its get-out move at its park pose.
    for a in ("agv1", "agv2", "agv3"):
        legs = plan.routes.agvs[a].legs
        out = next(l for l in legs if l.task == f"{a}.get_out")
        park = plant.agv(a).park
        assert math.hypot(out.waypoints[-1][0] - park.x, out.waypoints[-1][1] - park.y) < 1.0


def test_agvs_at_home_need_no_get_out():
    plant = load_plant()
    at_park = replace(plant, agvs=[replace(a, start=a.park) if a.park else a for a in plant.agvs])
    start = start_from_state(planning_plant(at_park))
    assert not start.tasks and start.offset_s == 0.0


def test_lane_depth_and_the_short_move_onto_the_roadmap():
    view = planning_plant(load_plant())
    st = view.stations["storage"]
    assert lane_depth(view, (st.docked_pose.x, st.docked_pose.y), 150.0) == ("storage", st.lane_mm)
    assert lane_depth(view, (st.approach.x, st.approach.y), 150.0)[0] is None  # at the mouth: on the roadmap
    # Beside a tape, where no planned path may go: a short straight move to the nearest free node.
    rm = Roadmap(view)
    fb = view.stations["fill_by"].approach.offset(300, 230)
    assert not rm.point_ok(fb.x, fb.y, ())
    pts = rm.path((fb.x, fb.y), (0.0, 0.0))
    assert pts[0] == (fb.x, fb.y) and math.hypot(pts[1][0] - fb.x, pts[1][1] - fb.y) < 600.0


def test_carried_vessels_go_back_to_storage_one_carrier_after_the_other():
    """agv1 (half-way down the mixer lane) and agv3 (beside fill_by's tape) carry vessels,
    agv2 stands docked at storage without one: agv2 leaves the storage lane first, then the
    carriers take it in turn, each putting its vessel down (a store task of its layer) before
    going home; routed and checked like every other move."""
    from pipeless.planning.start_state import Carried

    plant = _scattered(load_plant())
    view = planning_plant(plant)
    carried = {"agv1": Carried("chip", 0, True), "agv3": Carried("chip2", 1, False)}
    start = start_from_state(view, carried)
    stores = sorted((t for t in start.tasks if t.kind == "store"), key=lambda t: t.start)
    assert [(t.agv, t.piece, t.layer, t.station) for t in stores] == [
        ("agv1", "chip", 0, "storage"), ("agv3", "chip2", 1, "storage")]
    assert [t.detail["completes_layer"] for t in stores] == [True, False]
    agv2_out = next(t for t in start.tasks if t.agv == "agv2" and t.detail.get("undock"))
    assert stores[0].start >= agv2_out.end
    assert stores[1].start >= stores[0].end  # the storage lane, one carrier at a time
    for t in stores:  # each goes home only after putting its vessel down
        home = next(x for x in start.tasks if x.id == f"{t.agv}.get_out")
        assert home.start >= t.end and home.detail["from"] == "storage"
    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    plan = make_plan(rec, view, time_limit_s=2, from_state=True, carried=carried)
    assert not plan.routes.failures
    res = check(plan.routes, view)
    assert res.ok, res.violations[:3]
    first_job = min(t.start for t in plan.schedule.tasks if t.piece is not None and not t.detail.get("get_out"))
    assert first_job >= max(t.end for t in start.tasks)


def test_a_carrier_docked_at_storage_puts_its_vessel_down_where_it_stands():
    from pipeless.execute.actions import build_actions
    from pipeless.planning.start_state import Carried

    plant = _scattered(load_plant())
    view = planning_plant(plant)
    start = start_from_state(view, {"agv2": Carried("chip", 0, True)})
    mine = [t for t in start.tasks if t.agv == "agv2"]
    assert [t.id for t in mine] == ["agv2.get_out_store", "agv2.get_out"]
    assert mine[0].detail["dock_s"] == 0 and mine[0].detail["docked_at_start"]
    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    plan = make_plan(rec, view, time_limit_s=2, from_state=True, carried={"agv2": Carried("chip", 0, True)})
    acts = build_actions(plan, plant.hardening_s)["agv2"]
    assert [a.kind for a in acts[:3]] == ["op", "undock", "move"] and acts[0].op == "store"


def test_nothing_left_but_putting_the_last_vessel_back():
    """A resume whose only work is the put-back (the last layer was mixed) still plans it."""
    from pipeless.planning.recipe import Recipe
    from pipeless.planning.start_state import Carried

    plant = _scattered(load_plant())
    view = planning_plant(plant)
    empty = Recipe("rest", [], None, {})
    plan = make_plan(empty, view, time_limit_s=1, from_state=True, carried={"agv3": Carried("chip", 1, True)})
    assert [t.id for t in plan.schedule.tasks if t.kind == "store"] == ["agv3.get_out_store"]
    assert not plan.routes.failures and check(plan.routes, view).ok


def _one_layer_left(plant, piece: str, layers: int):
    """The recipe small.yaml leaves when the first `layers` layers of `piece` are finished."""
    from pipeless.planning.recipe import Piece, Recipe
    rec = load_recipe(ROOT / "examples/recipes/small.yaml", plant)
    return Recipe(rec.name, [Piece(p.name, p.layers[layers:]) for p in rec.pieces if p.layers[layers:]], rec.source, {})


def test_a_layer_under_way_goes_on_from_where_the_carrier_stands():
    """agv1 stands half-way down the mixer lane with chip's first layer filled, not mixed;
    agv3 stands beside fill_by's tape with a vessel still to be filled at fill_by. Neither
    vessel goes back to storage unfinished: agv1 backs out, docks at the mixer again and
    mixes; agv3 fills at fill_by and mixes once agv1 has left the mixer; each then puts its
    vessel down, which finishes the layer (no pick-up of it again), routed and checked."""
    from pipeless.planning.start_state import Carried

    plant = _scattered(load_plant())
    view = planning_plant(plant)
    fb = view.stations["fill_by"].times
    fill_s = fb.get("settle", 0.0) + fb["per_100ml"] * 0.5
    carried = {"agv1": Carried("chip", 0, False, ()), "agv3": Carried("chip2", 0, False, (("fill_by", fill_s, 50.0),))}
    start = start_from_state(view, carried)
    ops = {a: [(t.kind, t.station) for t in sorted(start.tasks, key=lambda t: t.start)
               if t.agv == a and t.kind != "travel"] for a in ("agv1", "agv3")}
    assert ops["agv1"] == [("mix", "mixer"), ("store", "storage")]
    assert ops["agv3"] == [("fill", "fill_by"), ("mix", "mixer"), ("store", "storage")]
    by_id = {t.id: t for t in start.tasks}
    assert by_id["agv3.get_out_mix"].start >= by_id["agv1.get_out_mix"].end  # the mixer, one after the other
    assert by_id["agv3.get_out_fill_fill_by"].detail["ml"] == 50.0
    assert all(by_id[f"{a}.get_out_store"].detail["completes_layer"] for a in ("agv1", "agv3"))
    rec = _one_layer_left(plant, "chip", 1)  # the continued layers are left out of the recipe
    plan = make_plan(rec, view, time_limit_s=2, from_state=True, carried=carried)
    assert not plan.routes.failures
    res = check(plan.routes, view)
    assert res.ok, res.violations[:3]
    # One pick-up: chip's second layer (numbered from 0 in the plan of what is left).
    assert [(t.piece, t.layer) for t in plan.schedule.tasks if t.kind == "pickup"] == [("chip", 0)]


def test_a_carrier_docked_where_its_layer_goes_on_works_there_without_docking_again():
    """Stopped docked at the mixer before the mix ended: the mix is done where it stands."""
    from pipeless.execute.actions import build_actions
    from pipeless.planning.start_state import Carried

    plant = load_plant()
    plant = replace(plant, agvs=[replace(a, start_docked="mixer") if a.name == "agv2" else a for a in plant.agvs])
    view = planning_plant(plant)
    carried = {"agv2": Carried("chip", 0, False, ())}
    start = start_from_state(view, carried)
    mine = [t for t in start.tasks if t.agv == "agv2"]
    assert [t.id for t in mine[:3]] == ["agv2.get_out_mix", "agv2.get_out_to_storage", "agv2.get_out_store"]
    assert mine[0].detail["dock_s"] == 0 and mine[0].detail["docked_at_start"]
    plan = make_plan(_one_layer_left(plant, "chip", 1), view, time_limit_s=2, from_state=True, carried=carried)
    assert not plan.routes.failures and check(plan.routes, view).ok
    acts = build_actions(plan, plant.hardening_s)["agv2"]
    assert [a.kind for a in acts[:3]] == ["op", "undock", "move"] and acts[0].op == "mix"


def test_a_resume_continues_the_layer_of_a_filled_vessel_from_its_journal():
    """From the journal's state: a vessel picked up and filled at fill_rb, not mixed, goes on
    with no fill left (the mixer next); one picked up only keeps its fill; a mixed one only
    goes down into storage. None of them is put back to be done again."""
    from pipeless.execute.journal import LayerProgress, ResumeState
    from pipeless.execute.run import _carried
    from pipeless.planning.recipe import Layer, Piece, Recipe

    plant = load_plant()
    recipe = Recipe("r", [Piece("a", (Layer({"red": 50.0}),)), Piece("b", (Layer({"red": 30.0, "yellow": 20.0}),)),
                          Piece("c", (Layer({"blue": 40.0}),))], None, {})
    st = ResumeState(run=None, vessels={"a": {"at": "agv:agv1"}, "b": {"at": "agv:agv2"}, "c": {"at": "agv:agv3"}},
                     in_progress={("a", 0): LayerProgress(steps_done={("pickup", "storage"), ("fill", "fill_rb")}),
                                  ("b", 0): LayerProgress(steps_done={("pickup", "storage"), ("fill", "fill_rb")}),
                                  ("c", 0): LayerProgress(steps_done={("fill", "fill_rb"), ("mix", "mixer")})})
    carried, skip = _carried(st, plant, set(), recipe)
    assert carried["agv1"].fills_left == () and carried["agv1"].continues
    assert [f[0] for f in carried["agv2"].fills_left] == ["fill_by"] and carried["agv2"].fills_left[0][2] == 20.0
    assert carried["agv3"].completes_layer and not carried["agv3"].continues
    assert all(c.finishes_layer for c in carried.values()) and skip == {}


def test_an_agv_waiting_in_front_of_the_lane_a_spare_backs_out_of_steps_aside():
    """battery.yaml with its spare put away docked at fill_by: agv1 waits at its start pose,
    just beyond the separation from fill_by's lane mouth, so no way out of that mouth passes
    it. agv1 first moves aside (to a free place clear of every station mouth, its home from
    then on), the spare gets out to a charger, and the recipe — its battery swap with that
    spare included — plans, routes and checks."""
    plant = load_plant(ROOT / "examples/plants/battery.yaml")
    plant = replace(plant, agvs=[replace(a, start_docked="fill_by") if a.spare else a for a in plant.agvs])
    view = planning_plant(plant)
    start = start_from_state(view)
    aside = start.route.agv("agv1").park
    assert aside is not None and start.home.agv("agv1").start == aside
    need = view.limits.footprint_mm + view.limits.safety_margin_mm + 45.0
    assert all(math.hypot(aside.x - st.approach.x, aside.y - st.approach.y) >= need for st in view.stations.values())
    first = min(start.tasks, key=lambda t: t.start)
    assert first.agv == "agv1" and first.detail["to"] == "park:agv1"
    rec = load_recipe(ROOT / "examples/recipes/battery-exchange.yaml", plant)
    with_battery = planning_view(plant)  # the plant's charge, so the swap is planned
    plan = make_plan(rec, with_battery, time_limit_s=2)
    assert [t.agv for t in plan.schedule.tasks if t.kind == "exchange"] == ["agv1"]
    assert not plan.routes.failures, plan.routes.failures
    res = check(plan.routes, with_battery)
    assert res.ok, res.violations[:3]


def test_a_spare_left_on_the_floor_goes_to_a_charger_another_agv_frees():
    """The spare (no park pose) stopped out on the floor while agv1 and agv2 (both with park
    poses) charge at the two chargers: agv1 leaves its charger for its park pose and the
    spare docks there, rather than stand in the way of the whole recipe."""
    plant = load_plant()
    moved = {"agv1": dict(start_docked="charger1"), "agv2": dict(start_docked="charger2"),
             "agv4": dict(start=Pose(300.0, -200.0, 1.0), start_docked=None)}
    plant = replace(plant, agvs=[replace(a, **moved.get(a.name, {})) for a in plant.agvs])
    view = planning_plant(plant)
    start = start_from_state(view)
    by_id = {t.id: t for t in start.tasks}
    assert by_id["agv1.get_out"].detail["to"] == "park:agv1" and start.home.agv("agv4").start_docked == "charger1"
    # The spare sets off for charger1 once agv1 is home (their ways to and from it would cross).
    assert by_id["agv4.get_out"].start >= by_id["agv1.get_out"].end
    plan = make_plan(load_recipe(ROOT / "examples/recipes/small.yaml", plant), view, time_limit_s=2, agvs=1,
                     from_state=True)
    assert not plan.routes.failures and check(plan.routes, view).ok


def test_carriers_that_need_each_others_places_go_on_step_by_step():
    """Where a demo resume once stopped: agv1 waits on the floor at fill_by's mouth with a
    fill there left, agv2 stands docked at storage with fills at fill_rb and fill_by left.
    Whole get-outs one after the other cannot work (agv1 needs storage, where agv2 waits;
    agv2 needs fill_by, in front of which agv1 waits); step by step they do: agv1 fills
    while agv2 goes to fill_rb, and each takes fill_by, the mixer and storage in turn."""
    from pipeless.planning.start_state import Carried

    plant = load_plant()
    moved = {"agv1": dict(start=Pose(20.3, -915.3, -1.5288)), "agv2": dict(start_docked="storage"),
             "agv3": dict(start=Pose(-915.2, 528.0, -0.2434))}
    plant = replace(plant, agvs=[replace(a, **moved.get(a.name, {})) for a in plant.agvs])
    view = planning_plant(plant)
    carried = {"agv1": Carried("sunrise", 2, False, (("fill_by", 5.0, 30.0),)),
               "agv2": Carried("sea", 1, False, (("fill_rb", 6.0, 40.0), ("fill_by", 6.0, 40.0)))}
    start = start_from_state(view, carried)
    by_id = {t.id: t for t in start.tasks}
    assert by_id["agv1.get_out_fill_fill_by"].start < by_id["agv2.get_out_fill_fill_by"].start
    assert by_id["agv2.get_out_fill_fill_rb"].start < by_id["agv1.get_out_store"].start
    from pipeless.planning.recipe import Recipe
    plan = make_plan(Recipe("rest", [], None, {}), view, time_limit_s=1, from_state=True, carried=carried)
    assert not plan.routes.failures, plan.routes.failures
    assert check(plan.routes, view).ok
