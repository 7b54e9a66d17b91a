"""`pipeless bench states`: plan a recipe from random plant states and check each plan."""

from __future__ import annotations

import click

from .bench import bench
from .bench_plan import _range
from .common import PLANT_HELP, TIME_LIMIT, TIME_LIMIT_HELP, bad_input, emit_json


@bench.command("states")
@click.argument("recipe", type=click.Path(dir_okay=False))
@click.option("--plant", "plant_path", type=click.Path(dir_okay=False), default=None, help=PLANT_HELP)
@click.option("--states", type=int, default=20, show_default=True, help="How many random plant states.")
@click.option("--agvs", default=None, help="Working AGVs, N or MIN-MAX (default: 1 to the plant's AGVs that may be moved).")
@click.option("--seed", type=int, default=1, show_default=True, help="Random seed (same seed, same states).")
@click.option("--time-limit", type=TIME_LIMIT, default=1.0, show_default=True, help=TIME_LIMIT_HELP)
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
def bench_states(recipe, plant_path, states, agvs, seed, time_limit, as_json):
    """Random plant states as a stopped run can leave them (AGVs docked, part-way down a
    lane, on the floor, at chargers; vessels at every stage; pieces part-done) → a plan
    from each state → the independent check. Exits 1 when a plan fails its check or a move
    could not be routed."""
    from ..bench.states import run_states
    from ..model.plant import PlantError
    from ..planning.reach import load_plant
    from ..planning.recipe import RecipeError, load_recipe

    try:
        plant = load_plant(plant_path)
        rec = load_recipe(recipe, plant)
    except (PlantError, RecipeError) as exc:
        bad_input(str(exc))
    if states < 1:
        bad_input("--states must be at least 1")
    n_movable = sum(1 for x in plant.agvs if x.movable)
    a = _range(agvs or f"1-{n_movable}", 1, n_movable, "agvs")

    def progress(i: int, r: dict) -> None:
        if not as_json:
            what = "ok" if r["ok"] else f"FAILED {r.get('error') or (r['route_failures'] + r['violations'])[:2]}"
            click.echo(f"[{i + 1}/{states}] {r['agvs']} AGV(s) {r['plan_s']:.1f} s: {what}", err=True)

    out = run_states(plant, rec, states, a, seed, time_limit, progress)
    if as_json:
        emit_json(out)
    else:
        click.echo(f"{states} states, {out['failed']} failed ({', '.join(map(str, out['failed_states'])) or 'none'}), "
                   f"slowest plan {out['plan_s_max']:.1f} s")
        for r in out["rows"]:
            if not r["ok"]:
                click.echo(f"  state {r['state']}: {r['describe']}")
    if not out["ok"]:
        raise SystemExit(1)
