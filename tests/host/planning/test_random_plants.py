"""Plans on plants nobody tuned them for: `bench plan --plants random` draws valid plants
(bench/plants.py), writes them out for `pipeless plan`, and the router fits the transits
that prioritized planning alone did not."""

from __future__ import annotations

import json
import random

from click.testing import CliRunner

from pipeless.bench.plan import run_bench
from pipeless.bench.plants import random_plant
from pipeless.cli import main
from pipeless.planning.check import check
from pipeless.planning.plan import make_plan
from pipeless.planning.reach import load_plant
from pipeless.planning.recipe import load_recipe


def _run(*args):
    return CliRunner(mix_stderr=False).invoke(main, list(args))


def test_random_plants_are_valid_and_varied():
    sizes, fleets, obstacles = set(), set(), set()
    for k in range(12):
        plant, doc, _draws = random_plant(random.Random(k))
        sizes.add((plant.floor[1] - plant.floor[0], plant.floor[3] - plant.floor[2]))
        fleets.add(len(plant.agvs))
        obstacles.add(len(plant.obstacles))
        assert sorted(a.robot_id for a in plant.agvs) == list(range(1, len(plant.agvs) + 1))
        assert {"storage", "mixing", "filling"} <= {s.type for s in plant.stations.values()}
        assert doc["name"] == plant.name
    assert len(sizes) >= 4 and fleets >= {1, 2, 3, 4} and len(obstacles) >= 3
    # The same seed draws the same plant.
    assert random_plant(random.Random(5))[1] == random_plant(random.Random(5))[1]


def test_bench_plan_random_writes_what_pipeless_plan_reproduces(tmp_path):
    r = _run("bench", "plan", "--plants", "random", "--instances", "2", "--pieces", "1", "--layers", "1",
             "--time-limit", "1", "--seed", "3", "--write-plants", str(tmp_path), "--json")
    assert r.exit_code in (0, 1), r.stderr
    out = json.loads(r.stdout)
    assert out["settings"]["plants"] == "random"
    for row in out["rows"]:
        assert "obstacles" in row["plant"] and row["plant_file"].startswith(str(tmp_path))
        plant = load_plant(row["plant_file"])  # the loader `pipeless plan` uses accepts it
        rec = load_recipe(row["recipe_file"], plant)
        assert rec.n_layers == row["layers"]
        again = _run("plan", row["recipe_file"], "--plant", row["plant_file"], "--agvs", str(row["agvs"]),
                     "--time-limit", "1", "--json")
        assert again.exit_code in (0, 1), again.stderr
        assert json.loads(again.stdout)["makespan"] == row["makespan"]
    for bad in (("--write-plants", str(tmp_path)), ("--plants", "random", "--plant", "x.yaml")):
        r = _run("bench", "plan", "--instances", "1", *bad)
        assert r.exit_code == 2 and "Traceback" not in r.stderr, r.stderr


def test_plans_hold_on_seeded_random_plants():
    """Random plants with 2–4 working AGVs (idle and spare ones beside them): every transit
    routed, the independent check passes. On instance 10 (a single-lane passage between a
    filling station and a charger, an AGV whose home lies beyond it) prioritized planning
    with one reversed priority left a transit unrouted on every re-schedule."""
    out = run_bench(load_plant(None), 30, (1, 5), (1, 3), (2, 4), 2.0, 11, random_plants=True, only={5, 10, 13})
    assert out["instances"] == 3 and out["unsolved"] == 0
    assert out["route_failures"] == 0, [r.get("first_route_failure") for r in out["rows"]]
    assert out["checker_violations"] == 0, [r["first_violation"] for r in out["rows"] if r["violations"]]
    assert all(r["agvs"] >= 2 and r["min_sep_mm"] >= 460 for r in out["rows"])
