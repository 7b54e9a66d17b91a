"""The planning benchmark (`pipeless bench plan`): random recipes → schedule (CP-SAT) →
routes → the independent check, with the figures per instance and overall."""

from __future__ import annotations

import math
import random
import time
from pathlib import Path

import yaml

from ..planning.check import check
from ..planning.plan import make_plan
from ..planning.recipe import Layer, Piece, Recipe
from ..planning.schedule import ScheduleError
from .plants import plant_yaml, random_plant


def random_recipe(rng: random.Random, pieces: tuple[int, int], layers: tuple[int, int], colours: list[str]):
    out = []
    for k in range(rng.randint(*pieces)):
        ls = []
        for _ in range(rng.randint(*layers)):
            cs = rng.sample(colours, rng.choice([1, 1, 2]) if len(colours) > 1 else 1)
            vol = rng.choice([40, 60, 80, 100])
            ls.append(Layer({c: vol / len(cs) for c in cs}))
        out.append(Piece(f"piece{k + 1}", tuple(ls)))
    return Recipe("random", out)


def run_bench(plant, instances: int, pieces, layers, agvs, time_limit_s: float, seed: int, trials: int = 1,
              progress=None, started=None, only: set[int] | None = None, random_plants: bool = False,
              write_dir: Path | None = None) -> dict:
    """The benchmark (used by `pipeless bench plan` and by tests).

    Plans go through plan.make_plan, i.e. on the same planning view of the plant that
    `pipeless run` executes (lane mouths, tape guards), with its re-scheduling retries.
    Router time per group (router_ms_max_group, router_ms_max): the thread CPU time of the
    group's own work (its nominal moves and its transits, every mode and retry) plus all
    whole-plan work (set-up, legs, dependency graph), the slowest group of every routing
    attempt of the instance counted, not only the last one's. CPU time, because wall time on a
    shared machine measures the neighbours; the wall time is router_wall_ms_max_group.
    started(i, row) is called as instance i (0-based) begins, with its size; progress(i, row)
    when it is done, with its figures. `only` (instance numbers from 1): plan just these; the
    others are still drawn from the generator, so instance k is the same recipe and AGV count
    as in the whole set. Every row names its instance number.

    random_plants: every instance on a plant of its own (plants.random_plant, drawn from the
    seed and the instance number, so `only` draws the same one) with at least the instance's
    AGV count (drawn within `agvs`) and perhaps more, idle or spare; the row names the plant's layout, and with
    write_dir each instance's plant and recipe are written there (plant-N.yaml,
    recipe-N.yaml) for `pipeless plan recipe-N.yaml --plant plant-N.yaml --agvs K`."""
    rng = random.Random(seed)
    colours = sorted({c for s in plant.of_type("filling") for c in s.colours})
    rows = []
    for i in range(instances):
        rec = random_recipe(rng, pieces, layers, colours)
        n_agvs = rng.randint(*agvs)
        if only is not None and i + 1 not in only:
            continue
        where: dict = {}
        p_i = plant
        if random_plants:
            p_i, doc, _ = random_plant(random.Random(f"{seed}:{i + 1}"), name=f"random-{seed}-{i + 1}",
                                       min_agvs=n_agvs)
            n_agvs = max(1, min(n_agvs, sum(1 for a in p_i.agvs if a.movable)))
            where = {"plant": describe(doc)}
            if write_dir is not None:
                where.update(write_instance(write_dir, i + 1, doc, rec, n_agvs, seed))
        if started:
            started(i, {"pieces": len(rec.pieces), "layers": rec.n_layers, "agvs": n_agvs, **where})
        t0 = time.perf_counter()
        try:
            plan = make_plan(rec, p_i, time_limit_s=time_limit_s, agvs=n_agvs, view=True)
        except ScheduleError as exc:
            rows.append({"instance": i + 1, "pieces": len(rec.pieces), "layers": rec.n_layers, "agvs": n_agvs,
                         "error": str(exc), **where})
            if progress:
                progress(i, rows[-1])
            continue
        total = time.perf_counter() - t0
        res = check(plan.routes, p_i, trials=trials, seed=seed + i)
        s = plan.schedule
        rows.append({"instance": i + 1, "pieces": len(rec.pieces), "layers": rec.n_layers, "agvs": n_agvs,
                     "makespan": s.makespan,
                     "lower_bound": s.lower_bound, "gap_pct": round(100 * s.gap, 3), "proven_optimal": s.proven_optimal,
                     "solve_s": round(s.solve_s, 3), "solver_capped": s.solver_capped, "plan_s": round(total, 2),
                     "router_ms_max_group": round(max(x["router_cpu_ms_max_group"] for x in plan.routes.attempts), 1),
                     "router_wall_ms_max_group": round(max(x["router_ms_max_group"] for x in plan.routes.attempts), 1),
                     "depgraph_ms": round(plan.routes.depgraph_ms, 1),
                     "attempts": len(plan.routes.attempts),
                     "route_failures": len(plan.routes.failures), "violations": len(res.violations),
                     "min_sep_mm": round(res.min_separation_mm, 1), "acyclic": res.acyclic,
                     "first_violation": res.violations[0] if res.violations else None,
                     "first_route_failure": plan.routes.failures[0] if plan.routes.failures else None, **where})
        if progress:
            progress(i, rows[-1])
    errors = [r for r in rows if "error" in r]
    rows_ok = [r for r in rows if "error" not in r]
    fin = [r["min_sep_mm"] for r in rows_ok if math.isfinite(r["min_sep_mm"])]
    return {"instances": len(rows),
            "proven_optimal": sum(r["proven_optimal"] for r in rows_ok),
            "max_gap_pct": max((r["gap_pct"] for r in rows_ok), default=0.0),
            "max_solve_s": max((r["solve_s"] for r in rows_ok), default=0.0),
            # Searches the wall-clock cap ended before their deterministic budget: their gap
            # depends on how busy the machine was.
            "solver_capped": sum(r["solver_capped"] for r in rows_ok),
            "router_ms_max": max((r["router_ms_max_group"] for r in rows_ok), default=0.0),
            "router_wall_ms_max": max((r["router_wall_ms_max_group"] for r in rows_ok), default=0.0),
            "depgraph_ms_max": max((r["depgraph_ms"] for r in rows_ok), default=0.0),
            "rescheduled": sum(1 for r in rows_ok if r["attempts"] > 1),
            "checker_violations": sum(r["violations"] for r in rows_ok),
            "unsolved": len(errors),
            "min_sep_mm": min(fin) if fin else None,
            "required_sep_mm": plant.limits.footprint_mm + plant.limits.safety_margin_mm,
            "instances_with_violations": sum(1 for r in rows_ok if r["violations"]),
            "route_failures": sum(r["route_failures"] for r in rows_ok),
            "settings": {"pieces": list(pieces), "layers": list(layers), "agvs": list(agvs),
                         "time_limit_s": time_limit_s, "seed": seed, "only": sorted(only) if only is not None else None,
                         "plants": "random" if random_plants else plant.name},
            "rows": rows}


def describe(doc: dict) -> str:
    """A drawn plant in one line: floor, stations, obstacles, AGVs."""
    f = doc["floor"]
    n_agv = len(doc["agvs"])
    spare = sum(1 for a in doc["agvs"] if a.get("spare"))
    return (f"{f['x_max'] - f['x_min']:.0f}×{f['y_max'] - f['y_min']:.0f} mm, {len(doc['stations'])} stations, "
            f"{len(doc['obstacles'])} obstacles, {n_agv} AGVs" + (f" ({spare} spare)" if spare else ""))


def recipe_doc(rec: Recipe) -> dict:
    return {"name": rec.name, "pieces": [
        {"name": p.name, "layers": [{"colours": sorted(l.colours), "volume_ml": round(l.volume_ml, 3)}
                                    for l in p.layers]} for p in rec.pieces]}


def write_instance(folder: Path, number: int, doc: dict, rec: Recipe, n_agvs: int, seed: int) -> dict:
    """plant-N.yaml and recipe-N.yaml in `folder`; their paths (for the row)."""
    folder.mkdir(parents=True, exist_ok=True)
    plant_file, recipe_file = folder / f"plant-{number}.yaml", folder / f"recipe-{number}.yaml"
    note = f"bench plan --plants random --seed {seed}, instance {number}"
    plant_file.write_text(plant_yaml(doc, f"{note}: pipeless plan {recipe_file.name} --plant {plant_file.name} "
                                          f"--agvs {n_agvs}"))
    recipe_file.write_text(f"# {note}\n" + yaml.safe_dump(recipe_doc(rec), sort_keys=False, default_flow_style=None))
    return {"plant_file": str(plant_file), "recipe_file": str(recipe_file)}
