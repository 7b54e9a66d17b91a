"""`pipeless bench run`: event-driven vs classic execution on the same instances and seeds."""

from __future__ import annotations

import click

from .bench import bench
from .common import emit_json, fail

DEFAULT_INSTANCES = ["examples/recipes/small.yaml", "examples/recipes/demo.yaml"]


def run_bench(recipes: list[str], seeds: list[int], time_limit_s: float = 10.0, progress=None) -> dict:
    """Run every recipe × seed with both strategies; JSON keys as in issue 6."""
    from ..execute.run import run_recipe

    runs = []
    for recipe in recipes:
        for seed in seeds:
            for strategy in ("event", "classic"):
                res = run_recipe(recipe, strategy=strategy, seed=seed, time_limit_s=time_limit_s)
                runs.append({"recipe": recipe, "strategy": strategy, "seed": seed,
                             "makespan_s": res.makespan_s, "min_sep_mm": res.min_sep_mm,
                             "worst_pos_mm": res.worst_pos_mm, "worst_heading_deg": res.worst_heading_deg,
                             "completed": res.completed, "collisions": res.collisions,
                             "realtime_factor": res.realtime_factor, "status": res.status,
                             "message": res.message})
                if progress:
                    progress(runs[-1])
    pairs = []
    for r in runs:
        if r["strategy"] == "event":
            c = next((x for x in runs if x["strategy"] == "classic" and x["recipe"] == r["recipe"]
                      and x["seed"] == r["seed"]), None)
            if c is not None:
                pairs.append((r, c))
    ratios = [e["makespan_s"] / c["makespan_s"] for e, c in pairs
              if e["completed"] and c["completed"] and c["makespan_s"] > 0]
    rtf = [r["realtime_factor"] for r in runs if r["realtime_factor"]]
    return {"runs": runs,
            "makespan_ratio": round(max(ratios), 3) if ratios else None,
            "makespan_ratio_note": ("event/classic, worst pair; null when no pair completed both"),
            "realtime_factor": round(min(rtf), 2) if rtf else None}


@bench.command("run")
@click.option("--recipe", "recipes", multiple=True, type=click.Path(dir_okay=False),
              help="Recipe(s) to compare (default: small and demo).")
@click.option("--seed", "seeds", multiple=True, type=int, help="Seed(s) (default: 0).")
@click.option("--time-limit", type=float, default=10.0, show_default=True, help="Scheduler time limit, s.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def bench_run(recipes, seeds, time_limit, as_json) -> None:
    """Event-driven vs classic (2015) execution: makespan, ratio, minimum separation, worst
    hand-over error and real-time factor, on the same recipes, plant and seeds."""
    from ..execute.run import RunError

    def progress(r):
        if not as_json:
            click.echo(f"  {r['recipe']} seed {r['seed']} {r['strategy']}: {r['status']}, "
                       f"makespan {r['makespan_s']:.0f} s", err=True)
    try:
        out = run_bench(list(recipes) or DEFAULT_INSTANCES, list(seeds) or [0], time_limit, progress)
    except RunError as exc:
        fail(str(exc), 2)
    if as_json:
        emit_json(out)
        return
    click.echo(f"{'recipe':34} {'strategy':8} {'seed':>4} {'done':>5} {'makespan s':>10} {'min sep mm':>10} "
               f"{'worst mm':>8} {'worst °':>7} {'×RT':>6}")
    for r in out["runs"]:
        click.echo(f"{r['recipe']:34} {r['strategy']:8} {r['seed']:>4} {str(r['completed']):>5} "
                   f"{r['makespan_s']:>10.1f} {r['min_sep_mm']:>10.0f} {r['worst_pos_mm']:>8.1f} "
                   f"{r['worst_heading_deg']:>7.2f} {r['realtime_factor']:>6.1f}")
    click.echo(f"makespan ratio (event/classic): {out['makespan_ratio']}; real-time factor (min): "
               f"{out['realtime_factor']}")
