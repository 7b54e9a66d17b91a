"""Planning from any state, on states nobody wrote by hand: random plant states (AGVs docked
in lanes, on a lane's tape, between waypoints, at chargers; vessels at every stage of their
layer; pieces part-done) on the example recipes and plants with 1..N working AGVs, each
planned from its state and checked by the independent checker; and random interruption
points of real simulated runs, resumed to completion with every layer done exactly once
and no collision. The larger sweep is `pipeless bench states`."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from pipeless.model.plant import load_plant
from pipeless.planning.check import check
from pipeless.planning.plan import make_plan
from pipeless.planning.random_state import draw_state
from pipeless.planning.recipe import load_recipe
from pipeless.planning.view import planning_plant

ROOT = Path(__file__).resolve().parents[3]
CASES = [  # recipe, plant, --agvs, seed
    ("small.yaml", "default.yaml", 1, 11), ("small.yaml", "default.yaml", 3, 12),
    ("bench-duo.yaml", "default.yaml", 2, 13), ("bench-trio.yaml", "default.yaml", 3, 14),
    ("battery-exchange.yaml", "battery.yaml", 1, 15), ("battery-exchange.yaml", "battery.yaml", 2, 16),
    ("six-by-three.yaml", "default.yaml", 2, 17),
]


def plan_drawn(recipe_file: str, plant_file: str, agvs: int, rng: random.Random):
    plant = load_plant(ROOT / "examples/plants" / plant_file)
    recipe = load_recipe(ROOT / "examples/recipes" / recipe_file, plant)
    st = draw_state(plant, recipe, rng, agvs)
    view = planning_plant(st.plant)
    plan = make_plan(st.recipe, view, time_limit_s=1.0, agvs=agvs, from_state=True, carried=st.carried)
    return st, view, plan


@pytest.mark.parametrize("recipe_file,plant_file,agvs,seed", CASES)
def test_a_random_state_plans_and_checks(recipe_file, plant_file, agvs, seed):
    st, view, plan = plan_drawn(recipe_file, plant_file, agvs, random.Random(seed))
    why = st.describe()
    assert not plan.routes.failures, (why, plan.routes.failures)
    res = check(plan.routes, view)
    assert res.ok, (why, res.violations[:3])
    tasks = plan.schedule.tasks
    # Every layer left is stored once; every carried vessel is put down once, finishing its
    # layer, after the fills it had left and a mix unless it was mixed.
    stores = [(t.piece, t.layer) for t in tasks if t.kind == "store" and not t.detail.get("get_out")]
    assert sorted(stores) == sorted((p.name, i) for p in st.recipe.pieces for i in range(len(p.layers))), why
    for agv, c in st.carried.items():
        mine = [t for t in sorted(tasks, key=lambda t: t.start) if t.agv == agv and t.detail.get("get_out")
                and t.kind != "travel"]
        want = [("fill", f) for f, _op, _ml in c.fills_left or ()] + ([("mix", None)] if c.continues else [])
        got = [(t.kind, t.station if t.kind == "fill" else None) for t in mine[:-1]]
        assert sorted(got) == sorted(want) and mine[-1].kind == "store", (why, agv, got, want)
        assert mine[-1].detail["completes_layer"] and (mine[-1].piece, mine[-1].layer) == (c.piece, c.layer)


@pytest.mark.parametrize("recipe_file,plant_file,agvs,seed", [("small.yaml", "default.yaml", 2, 5)])
def test_a_run_stopped_at_a_random_time_resumes_to_completion(tmp_path, recipe_file, plant_file, agvs, seed):
    """A simulated run (the real firmware, camera and stations) stopped at a random plant
    time and resumed: it completes with every layer done exactly once and no collision, and
    the resumed part has its physical limit."""
    from pipeless.execute.resume_sweep import journal_outcome
    from pipeless.execute.run import run_recipe

    rng = random.Random(seed)
    at = round(rng.uniform(60.0, 300.0), 1)
    journal = tmp_path / "j.jsonl"
    first = run_recipe(ROOT / "examples/recipes" / recipe_file, ROOT / "examples/plants" / plant_file,
                       journal_path=journal, time_limit_s=1, use_agvs=agvs, stop_after_plant_s=at)
    assert first.status == "interrupted", (at, first.message)
    res = run_recipe(None, resume=journal, time_limit_s=1)
    assert res.completed and res.collisions == 0, (at, res.message)
    o = journal_outcome(journal)
    assert o["layers_once"] == o["layers"] and not o["layers_repeated"] and o["collision_events"] == 0, (at, o)
    assert res.limit["kind"] == "from_state" and 0 < res.limit_s and res.limit_ratio >= 1.0, (at, res.limit)
