"""`pipeless plan` and `pipeless schedule`: thin click commands over pipeless.planning."""

from __future__ import annotations

import re
import time
from pathlib import Path

import click

from ..planning.view import HANDOVER_MIN_S, MOUTH_MM
from .common import (AGVS_HELP, DEFAULT_SCHEDULE_BUDGET_S, EXIT_FAILED, PLANT_HELP, TIME_LIMIT,
                     WALL_TIME_LIMIT_HELP, bad_input, emit_json, fail, output_dir, output_file, parse_agvs,
                     separation_mm)


# Why `plan`/`run` and `schedule` give different makespans for one recipe (planning/view.py).
ROUTING_ROOM = (f"the room the router needs: approach poses {MOUTH_MM:g} mm out of each lane and at least "
                f"{HANDOVER_MIN_S:g} s between two AGVs at one station")


def task_name(task_id: str) -> str:
    """A task id as people read it: layers counted from 1, as in the plan's Gantt chart
    ("sunrise.L0.pickup" -> "sunrise·1.pickup")."""
    return re.sub(r"\.L(\d+)(?=\.|$)", lambda m: f"·{int(m.group(1)) + 1}", task_id)


def load_inputs(recipe: str, plant_path: str | None):
    """Recipe and plant, validated (errors carry file:line:col); notes on what they imply."""
    from ..planning.reach import load_plant
    from ..planning.recipe import load_recipe, storage_note

    plant = load_plant(plant_path)
    rec = load_recipe(recipe, plant)
    note = storage_note(rec, plant)
    if note:
        click.echo(f"note: {note}", err=True)
    return rec, plant


def schedule_summary(sched) -> dict:
    return {"makespan": sched.makespan, "lower_bound": sched.lower_bound, "gap": round(sched.gap, 5),
            "proven_optimal": sched.proven_optimal, "status": sched.status, "solve_s": round(sched.solve_s, 3),
            "agvs": sched.agvs, "warnings": sched.warnings}


@click.command("schedule")
@click.argument("recipe", type=click.Path(dir_okay=False))
@click.option("--plant", "plant_path", type=click.Path(dir_okay=False), default=None,
              help=PLANT_HELP)
@click.option("--time-limit", type=TIME_LIMIT, default=None, help=WALL_TIME_LIMIT_HELP)
@click.option("--agvs", default=None, help=AGVS_HELP)
@click.option("--json", "as_json", is_flag=True, help="Print the schedule as JSON.")
def schedule_cmd(recipe, plant_path, time_limit, agvs, as_json):
    """Schedule RECIPE on the plant (CP-SAT): makespan, bound, gap and every task."""
    from ..planning.schedule import schedule

    rec, plant = load_inputs(recipe, plant_path)
    sched = schedule(rec, plant, time_limit_s=time_limit or DEFAULT_SCHEDULE_BUDGET_S, agvs=parse_agvs(agvs, plant),
                     wall_limit_s=time_limit)
    if as_json:
        d = schedule_summary(sched)
        d["tasks"] = sched.to_dict()["tasks"]
        d["battery"] = sched.battery
        emit_json(d)
        return
    s = schedule_summary(sched)
    click.echo(f"makespan {s['makespan']:.1f} s   lower bound {s['lower_bound']:.1f} s   gap {100 * sched.gap:.2f} %   "
               f"{'proven optimal' if sched.proven_optimal else 'not proven optimal'}   ({sched.solve_s:.1f} s, {len(sched.agvs)} AGVs)")
    click.echo(f"(the schedule alone; `pipeless plan` and `pipeless run` schedule with {ROUTING_ROOM}, so their "
               "makespan can be longer)")
    for w in sched.warnings:
        click.echo(f"warning: {w}")
    click.echo(f"{'start':>8} {'end':>8}  {'agv':<6} {'kind':<9} {'station':<9} task")
    for t in sched.tasks:
        click.echo(f"{t.start:8.1f} {t.end:8.1f}  {t.agv or '-':<6} {t.kind:<9} {t.station or '-':<9} {task_name(t.id)}")


@click.command("plan")
@click.argument("recipe", type=click.Path(dir_okay=False))
@click.option("--plant", "plant_path", type=click.Path(dir_okay=False), default=None,
              help=PLANT_HELP)
@click.option("--time-limit", type=TIME_LIMIT, default=None, help=WALL_TIME_LIMIT_HELP)
@click.option("--agvs", default=None, help=AGVS_HELP)
@click.option("--out", type=click.Path(dir_okay=False), default=None, help="Write the plan (schedule + routes) as JSON here.")
@click.option("--report", "report_dir", type=click.Path(file_okay=False), default=None,
              help="Write gantt.png, paths.png and plan.json into this directory.")
@click.option("--json", "as_json", is_flag=True, help="Print a summary as JSON.")
def plan_cmd(recipe, plant_path, time_limit, agvs, out, report_dir, as_json):
    """Schedule RECIPE, route every AGV collision-free, check the result independently."""
    from ..planning.check import check
    from ..planning.plan import make_plan
    from ..planning.view import planning_view

    rec, plant = load_inputs(recipe, plant_path)
    chosen = parse_agvs(agvs, plant)
    output_file(out, "--out")
    output_dir(report_dir, "--report")
    # Plain lines (a bar shows nothing off a terminal and leaves its label before the next message).
    t0 = time.perf_counter()
    budget = f"at most {time_limit:g} s" if time_limit else f"budget {DEFAULT_SCHEDULE_BUDGET_S:g} deterministic s"
    click.echo(f"planning: scheduling ({budget}) and routing every AGV …", err=True)
    # The view `pipeless run` executes (lane mouths, tape guards), so the plan shown
    # is the plan run.
    plan = make_plan(rec, plant, time_limit_s=time_limit or DEFAULT_SCHEDULE_BUDGET_S, agvs=chosen, view=True,
                     wall_limit_s=time_limit)
    click.echo(f"planning: checking the routes independently ({time.perf_counter() - t0:.0f} s so far) …", err=True)
    result = check(plan.routes, planning_view(plant))
    files = {}
    if out:
        from ..planning.plan import plan_inputs

        # What `pipeless run --plan` checks it against; a plan the checker rejected is kept for
        # study but run refuses it.
        plan.inputs = plan_inputs(rec, plant, chosen, checked_ok=result.ok and not plan.routes.failures)
        Path(out).write_text(plan.to_json())
        files["plan"] = out
    if report_dir:
        from ..planning.plot import write_report

        files.update(write_report(plan, plant, Path(report_dir)))
    summary = schedule_summary(plan.schedule)
    summary.update({"router_ms": round(plan.routes.router_ms, 1), "router_ms_max_group": round(plan.routes.router_ms_max_group, 1),
                    "router_cpu_ms_max_group": round(plan.routes.router_cpu_ms_max_group, 1),
                    "groups": len(plan.routes.groups), "route_failures": plan.routes.failures,
                    "check": {"ok": result.ok, "min_separation_mm": round(result.min_separation_mm, 1),
                              "required_mm": result.required_mm, "acyclic": result.acyclic,
                              "dependencies": result.dependencies, "robust_trials": result.robust_trials,
                              "robust_min_separation_mm": round(result.robust_min_separation_mm, 1),
                              "violations": result.violations[:20]},
                    "files": files})
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"makespan {plan.schedule.makespan:.1f} s (bound {plan.schedule.lower_bound:.1f} s, gap {100 * plan.schedule.gap:.2f} %"
                   f"{', optimal' if plan.schedule.proven_optimal else ''}); routed {len(plan.routes.groups)} groups in "
                   f"{plan.routes.router_ms:.0f} ms (slowest group {plan.routes.router_ms_max_group:.0f} ms, "
                   f"{plan.routes.router_cpu_ms_max_group:.0f} ms of CPU)")
        click.echo(f"check: {'OK' if result.ok else 'FAILED'}; min separation {separation_mm(result.min_separation_mm)} "
                   f"(need {result.required_mm:.0f}); {result.dependencies} dependencies, acyclic: {result.acyclic}; "
                   f"delay trials {result.robust_trials} (min {separation_mm(result.robust_min_separation_mm)})")
        click.echo(f"(scheduled with {ROUTING_ROOM}, so the makespan can be longer than `pipeless schedule` "
                   "gives for the same recipe)")
        for w in plan.schedule.warnings:
            click.echo(f"warning: {w}")
        for v in result.violations[:20]:
            click.echo(f"violation: {v}")
        for k, v in files.items():
            click.echo(f"{k}: {v}")
        if out and result.ok and not plan.routes.failures:
            click.echo(f"run it: pipeless run {recipe}{f' --plant {plant_path}' if plant_path else ''} --plan {out}")
    if not result.ok:
        fail("the independent check rejected the plan (violations above)", EXIT_FAILED)
    if plan.routes.failures:
        fail(f"{len(plan.routes.failures)} transit(s) could not be routed collision-free (see route_failures)", EXIT_FAILED)


COMMANDS = [plan_cmd, schedule_cmd]
