"""The run benchmark (`pipeless bench run`): event-driven vs classic (2015) execution on the same instances and seeds.

Every recipe × seed is run twice on the default simulated plant (firmware and camera in the
loop), once per strategy, with the same plan (planning is deterministic) and the same
simulator seed. Figures per run: makespan, minimum separation, worst dock hand-over error,
completed; overall:

* makespan_ratio — the geometric mean, over the (recipe, seed) pairs in which *both* runs
  completed, of event makespan / classic makespan (each pair counts once, whatever its
  length; the worst pair is given too, as makespan_ratio_worst). Null if no pair completed.
* limit_ratio (per run) — makespan / limit_s, the run's physical limit (planning/limit.py);
  limit_ratio_event — their geometric mean over the completed event runs.
* realtime_factor — the slowest run's plant seconds per wall second of its execution loop
  (planning excluded). Wall time depends on what else the machine is doing; cpu_s per run
  is the process CPU time of that run.
"""

from __future__ import annotations

import math
import time
from typing import Callable

from ..execute.run import run_recipe

DEFAULT_INSTANCES = ["examples/recipes/small.yaml", "examples/recipes/bench-duo.yaml",
                     "examples/recipes/bench-trio.yaml"]
DEFAULT_SEEDS = [0, 1]
STRATEGIES = ("event", "classic")
RATIO_BAR = 0.6   # the bar: event makespan ≤ 0.6 × classic


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else x


def summarize(runs: list[dict]) -> dict:
    """Pairs event/classic by (recipe, seed) and computes the overall figures (see module doc)."""
    by_key = {(r["recipe"], r["seed"], r["strategy"]): r for r in runs}
    pairs = []
    for (recipe, seed, strategy), e in by_key.items():
        if strategy != "event":
            continue
        c = by_key.get((recipe, seed, "classic"))
        if c is None:
            continue
        ok = bool(e["completed"] and c["completed"] and c["makespan_s"] > 0)
        pairs.append({"recipe": recipe, "seed": seed, "event_s": e["makespan_s"], "classic_s": c["makespan_s"],
                      "ratio": round(e["makespan_s"] / c["makespan_s"], 3) if ok else None})
    ratios = [p["ratio"] for p in pairs if p["ratio"] is not None]
    geo = math.exp(sum(math.log(x) for x in ratios) / len(ratios)) if ratios else None
    rtf = [r["realtime_factor"] for r in runs if r.get("realtime_factor")]
    lims = [r["limit_ratio"] for r in runs if r["strategy"] == "event" and r.get("limit_ratio")]
    return {
        "pairs": pairs,
        "makespan_ratio": round(geo, 3) if geo is not None else None,
        "makespan_ratio_definition": "geometric mean over (recipe, seed) pairs where both strategies "
                                     "completed of event makespan / classic makespan",
        "makespan_ratio_worst": round(max(ratios), 3) if ratios else None,
        "pairs_incomplete": sum(1 for p in pairs if p["ratio"] is None),
        "ratio_bar": RATIO_BAR,
        "meets_bar": bool(ratios) and max(ratios) <= RATIO_BAR and all(p["ratio"] is not None for p in pairs),
        "limit_ratio_event": round(math.exp(sum(math.log(x) for x in lims) / len(lims)), 3) if lims else None,
        "realtime_factor": round(min(rtf), 2) if rtf else None,
        "realtime_factor_definition": "slowest run: plant seconds per wall second of the execution loop",
    }


def run_bench(recipes: list[str], seeds: list[int], time_limit_s: float = 10.0,
              progress: Callable[[int, dict], None] | None = None) -> dict:
    """Run every recipe × seed with both strategies (the figures of the module docstring)."""
    runs = []
    for recipe in recipes:
        for seed in seeds:
            for strategy in STRATEGIES:
                cpu0, wall0 = time.process_time(), time.perf_counter()
                res = run_recipe(recipe, strategy=strategy, seed=seed, time_limit_s=time_limit_s)
                runs.append({"recipe": recipe, "strategy": strategy, "seed": seed,
                             "makespan_s": res.makespan_s, "min_sep_mm": _finite(res.min_sep_mm),
                             "worst_pos_mm": res.worst_pos_mm, "worst_heading_deg": res.worst_heading_deg,
                             "completed": res.completed,
                             "planned_makespan_s": res.planned_makespan_s, "collisions": res.collisions,
                             "limit_s": res.limit_s, "limit_ratio": res.limit_ratio,
                             "limit_kind": res.limit.get("kind"),
                             "handovers": len(res.handovers),
                             "dock_retries": sum(1 for h in res.handovers if h.get("attempt", 1) > 1),
                             "status": res.status, "message": res.message,
                             "realtime_factor": res.realtime_factor,
                             "cpu_s": round(time.process_time() - cpu0, 1),
                             "wall_s": round(time.perf_counter() - wall0, 1), "journal": res.journal})
                if progress:
                    progress(len(runs), runs[-1])
    return {"runs": runs, **summarize(runs)}
