"""The from-state planning benchmark (`pipeless bench states`): random plant states
(planning/random_state.py) of one recipe and plant, each planned from its state and checked
by the independent checker."""

from __future__ import annotations

import random
import time

from ..planning.check import check
from ..planning.plan import make_plan
from ..planning.random_state import draw_state
from ..planning.schedule import ScheduleError
from ..planning.view import planning_plant


def run_states(plant, recipe, states: int, agvs: tuple[int, int], seed: int, time_limit_s: float,
               progress=None) -> dict:
    """`states` random states (state i from seed·1000 + i, its working AGV count drawn from
    `agvs`), each planned from its state (make_plan, from_state) and checked. A row per
    state; `ok` when every plan routed every move and passed the check."""
    rows = []
    for i in range(states):
        rng = random.Random(seed * 1000 + i)
        k = rng.randint(*agvs)
        st = draw_state(plant, recipe, rng, k)
        row = {"state": i + 1, "agvs": k, "places": st.places, "describe": st.describe()}
        t0 = time.perf_counter()
        try:
            view = planning_plant(st.plant)
            plan = make_plan(st.recipe, view, time_limit_s=time_limit_s, agvs=k, from_state=True, carried=st.carried)
        except ScheduleError as exc:
            row.update(ok=False, error=str(exc), plan_s=round(time.perf_counter() - t0, 2))
        else:
            res = check(plan.routes, view)
            get_out = [t for t in plan.schedule.tasks if t.detail.get("get_out")]
            row.update(ok=res.ok and not plan.routes.failures, plan_s=round(time.perf_counter() - t0, 2),
                       route_failures=list(plan.routes.failures), violations=res.violations[:5],
                       get_out_s=round(max((t.end for t in get_out), default=0.0), 1),
                       makespan=plan.schedule.makespan, min_sep_mm=round(res.min_separation_mm, 1))
        rows.append(row)
        if progress:
            progress(i, row)
    bad = [r for r in rows if not r["ok"]]
    return {"states": states, "seed": seed, "failed": len(bad), "failed_states": [r["state"] for r in bad],
            "unsolved": sum(1 for r in rows if "error" in r),
            "plan_s_max": max((r["plan_s"] for r in rows), default=0.0), "rows": rows, "ok": not bad}
