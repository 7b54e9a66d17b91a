"""`pipeless bench plan`: schedule, route and check random recipes; report the figures."""

from __future__ import annotations

import math
import time
from pathlib import Path

import click

from ..bench.plan import run_bench
from .bench import bench
from .common import PLANT_HELP, TIME_LIMIT, TIME_LIMIT_HELP, bad_input, emit_json, separation_mm


def _range(text: str, lo: int, hi: int, what: str) -> tuple[int, int]:
    try:
        parts = [int(p) for p in text.split("-")]
    except ValueError:
        bad_input(f"--{what} must be N or MIN-MAX, got {text!r}")
    a, b = (parts[0], parts[-1])
    if len(parts) > 2 or not lo <= a <= b <= hi:
        bad_input(f"--{what} must be within {lo}-{hi}, got {text!r}")
    return a, b


def _instance_numbers(text: str, instances: int) -> set[int]:
    """--only: instance numbers from 1 to --instances, separated by commas."""
    try:
        nums = {int(p) for p in text.split(",")}
    except ValueError:
        bad_input(f"--only must be instance numbers separated by commas, got {text!r}")
    if not nums or not all(1 <= k <= instances for k in nums):
        bad_input(f"--only must name instances from 1 to {instances} (--instances), got {text!r}")
    return nums


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


@bench.command("plan")
@click.option("--instances", type=int, default=12, show_default=True, help="How many random recipes.")
@click.option("--pieces", default="1-8", show_default=True, help="Pieces per recipe, N or MIN-MAX.")
@click.option("--layers", default="1-4", show_default=True, help="Layers per piece, N or MIN-MAX.")
@click.option("--agvs", default=None, help="AGVs, N or MIN-MAX (default: 1 to the plant's AGVs that may be moved; 1-4 with --plants random).")
@click.option("--time-limit", type=TIME_LIMIT, default=5.0, show_default=True, help=TIME_LIMIT_HELP)
@click.option("--seed", type=int, default=1, show_default=True,
              help="Random seed of the generated recipes and AGV counts (same seed, same instances).")
@click.option("--only", default=None, metavar="N[,N...]",
              help="Plan only these instances (numbered from 1, as in the progress lines); the set is the "
                   "same as without it, so instance N is the same recipe and AGV count.")
@click.option("--plant", "plant_path", type=click.Path(dir_okay=False), default=None, help=PLANT_HELP)
@click.option("--plants", "plants", type=click.Choice(["plant", "random"]), default="plant", show_default=True,
              help="plant: every instance on --plant; random: every instance on a random valid plant of its "
                   "own (floor, stations, 0-3 obstacles, 1-4 AGVs; drawn from --seed and the instance number).")
@click.option("--write-plants", "write_dir", type=click.Path(file_okay=False), default=None, metavar="DIR",
              help="With --plants random: write each instance's plant-N.yaml and recipe-N.yaml into DIR, "
                   "to reproduce it with pipeless plan.")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
def bench_plan(instances, pieces, layers, agvs, time_limit, seed, only, plant_path, plants, write_dir, as_json):
    """Random recipes → schedule (CP-SAT) → routes → independent check.

    Exits 1 when the checker finds a violation, a transit could not be routed or an
    instance could not be scheduled. With --plants random each instance draws a plant of its
    own; the progress lines and rows name it (and --write-plants keeps it)."""
    from ..model.plant import PlantError
    from ..planning.reach import load_plant

    try:
        plant = load_plant(plant_path)
    except PlantError as exc:
        bad_input(str(exc))
    if write_dir is not None and plants != "random":
        bad_input("--write-plants needs --plants random (the plant of every other instance is --plant)")
    if plants == "random" and plant_path is not None:
        bad_input("--plants random draws every instance's plant; leave out --plant")
    p, l = _range(pieces, 1, 40, "pieces"), _range(layers, 1, 10, "layers")
    n_movable = 4 if plants == "random" else sum(1 for x in plant.agvs if x.movable)
    a = _range(agvs or f"1-{n_movable}", 1, n_movable, "agvs")
    if instances < 1:
        bad_input("--instances must be at least 1")
    chosen = _instance_numbers(only, instances) if only is not None else None
    t0 = time.perf_counter()

    def started(i: int, r: dict) -> None:
        on = f" (plant {r['plant']}{', ' + r['plant_file'] if 'plant_file' in r else ''})" if "plant" in r else ""
        click.echo(f"[{i + 1}/{instances} {time.perf_counter() - t0:5.0f} s] {_plural(r['pieces'], 'piece')} "
                   f"({_plural(r['layers'], 'layer')} in all) on {_plural(r['agvs'], 'AGV')}{on}: planning …", err=True)

    def progress(i: int, r: dict) -> None:
        if "error" in r:
            what = f"unsolved: {r['error']}"
        else:
            quality = "optimal" if r["proven_optimal"] else f"gap {r['gap_pct']:.1f} %"
            if r["solver_capped"]:
                quality += " (the solver's wall-clock cap ended its search: the machine is busy)"
            what = (f"makespan {r['makespan']:.0f} s, {quality}, "
                    f"{r['violations']} violations, min separation {separation_mm(r['min_sep_mm'])}, planned in {r['plan_s']:.1f} s")
            if r["route_failures"]:
                what += f"; {_plural(r['route_failures'], 'route failure')}: {r['first_route_failure']}"
        click.echo(f"[{i + 1}/{instances} {time.perf_counter() - t0:5.0f} s] {what}", err=True)

    which = f"{len(chosen)} of {instances}" if chosen is not None else f"{instances}"
    click.echo(f"bench plan: {which} random recipes, scheduler budget {time_limit:g} s each", err=True)
    out = run_bench(plant, instances, p, l, a, time_limit, seed, progress=progress, started=started, only=chosen,
                    random_plants=plants == "random", write_dir=Path(write_dir) if write_dir else None)
    failed = out["checker_violations"] or out["route_failures"] or out["unsolved"]
    if as_json:
        emit_json(out)
        raise SystemExit(1 if failed else 0)
    click.echo(f"{'#':>3} {'pcs':>3} {'lay':>3} {'agv':>3} {'makespan':>9} {'gap%':>6} {'opt':>3} {'solve s':>7} "
               f"{'group ms':>8} {'viol':>4} {'min sep':>7}")
    for r in out["rows"]:
        i = r["instance"] - 1
        if "error" in r:
            click.echo(f"{i + 1:>3} {r['pieces']:>3} {r['layers']:>3} {r['agvs']:>3}  unsolved: {r['error']}")
            continue
        click.echo(f"{i + 1:>3} {r['pieces']:>3} {r['layers']:>3} {r['agvs']:>3} {r['makespan']:>9.1f} {r['gap_pct']:>6.2f} "
                   f"{'yes' if r['proven_optimal'] else 'no':>3} {r['solve_s']:>7.2f} {r['router_ms_max_group']:>8.0f} "
                   f"{r['violations']:>4} {separation_mm(r['min_sep_mm']).removesuffix(' mm'):>7}")
    click.echo(f"instances {out['instances']}, proven optimal {out['proven_optimal']}, max gap {out['max_gap_pct']:.2f} %, "
               f"max solve {out['max_solve_s']:.2f} s, slowest group {out['router_ms_max']:.0f} ms CPU "
               f"({out['router_wall_ms_max']:.0f} ms wall), dependency graph ≤ {out['depgraph_ms_max']:.0f} ms, "
               f"checker violations {out['checker_violations']}, unsolved {out['unsolved']}, min separation {separation_mm(out['min_sep_mm'] if out['min_sep_mm'] is not None else math.inf)} "
               f"(need {out['required_sep_mm']:.0f})")
    if out["solver_capped"]:
        click.echo(f"{_plural(out['solver_capped'], 'search')} stopped at the solver's wall-clock cap before its "
                   "deterministic budget (the machine is busy): their gaps depend on the load")
    if failed:
        raise SystemExit(1)
