"""A plan = schedule + routes, as executed by `pipeless run` and written by `pipeless plan`."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..model.plant import Plant
from .recipe import Recipe
from .route import Routes, route
from .schedule import Schedule, schedule
from .start_state import start_from_state, starts_in_a_work_lane
from .travel import TravelModel, param
from .view import planning_view

PLAN_FORMAT = 1


@dataclass
class Plan:
    recipe_name: str
    plant_name: str
    schedule: Schedule
    routes: Routes
    # What the plan was made from (plan_inputs), so that a plan file read back can be checked
    # against the recipe and plant it is to run on.
    inputs: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"format": PLAN_FORMAT, "recipe": self.recipe_name, "plant": self.plant_name,
             "schedule": self.schedule.to_dict(), "routes": self.routes.to_dict()}
        if self.inputs:
            d["inputs"] = self.inputs
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def from_dict(cls, d: dict) -> "Plan":
        if d.get("format") != PLAN_FORMAT:
            raise ValueError(f"unsupported plan format {d.get('format')!r} (expected {PLAN_FORMAT})")
        return cls(d["recipe"], d["plant"], Schedule.from_dict(d["schedule"]), Routes.from_dict(d["routes"]),
                   dict(d.get("inputs") or {}))

    @classmethod
    def from_json(cls, text: str) -> "Plan":
        return cls.from_dict(json.loads(text))


class PlanFileError(ValueError):
    """A plan file that cannot be run here (names the file and what does not match)."""


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def plan_inputs(recipe: Recipe, plant: Plant, agvs, curves: bool = True, checked_ok: bool = False) -> dict:
    """The inputs a plan depends on: both files' SHA-256 (so an edited file makes the plan
    stale), the AGV choice, whether corners may be arcs, and whether the independent check
    (planning/check.py) passed it with every transit routed."""
    return {"recipe_sha256": _sha256(recipe.source), "plant_sha256": _sha256(plant.source),
            "recipe_file": str(Path(recipe.source).absolute()), "plant_file": str(Path(plant.source).absolute()),
            "agvs": agvs, "curves": curves, "checked_ok": checked_ok}


def read_plan_file(path, recipe: Recipe, plant: Plant, curves: bool = True) -> Plan:
    """The plan in `path` (written by `pipeless plan --out`) if it was made for exactly this
    recipe and plant file and may be driven as `curves` says; PlanFileError otherwise."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise PlanFileError(f"{path}: cannot read the plan: {exc.strerror or exc}") from None
    try:
        doc = json.loads(text)
        if not isinstance(doc, dict):
            raise ValueError(f"a JSON {type(doc).__name__}, expected an object")
        plan = Plan.from_dict(doc)
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        what = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
        raise PlanFileError(f"{path}: not a plan written by `pipeless plan --out` ({what})") from None
    got = plan.inputs
    if not got.get("recipe_sha256") or not got.get("plant_sha256"):
        raise PlanFileError(f"{path}: the plan does not say which recipe and plant it was made for; "
                            "write it again with `pipeless plan RECIPE --out FILE`")
    for kind, obj in (("recipe", recipe), ("plant", plant)):
        if got[f"{kind}_sha256"] != _sha256(obj.source):
            raise PlanFileError(f"{path}: made for the {kind} file {got.get(f'{kind}_file')} as it was then, not "
                                f"for {obj.source} as it is now; plan again with `pipeless plan`")
    if got.get("checked_ok") is not True:
        raise PlanFileError(f"{path}: the independent check rejected this plan (or a transit could not be "
                            "routed); a run executes only a checked plan")
    if got.get("curves", True) and not curves:
        raise PlanFileError(f"{path}: the plan drives corners on arcs, which this run cannot (the classic "
                            "strategy or a VDA 5050 vehicle turns in place); plan again for it")
    if any(t.kind == "exchange" for t in plan.schedule.tasks):
        raise PlanFileError(f"{path}: the plan has battery exchanges; a run decides them from telemetry, so "
                            "run the recipe without --plan")
    return plan


def _nothing_left(start) -> Schedule:
    """The empty schedule of a resumed run whose only work left is the get-out moves (the
    last vessels put back into storage finish the recipe)."""
    return Schedule(tasks=[], makespan=0.0, lower_bound=0.0, gap=0.0, proven_optimal=True, status="OPTIMAL",
                    solve_s=0.0, agvs=sorted({t.agv for t in start.tasks}))


def make_plan(recipe: Recipe, plant: Plant, time_limit_s: float = 10.0, agvs=None, retries: int = 4,
              view: bool = False, from_state: bool = False, carried: dict | None = None,
              curves: bool = True, wall_limit_s: float | None = None) -> Plan:
    """Schedule the recipe, then route the schedule.

    view=True plans on the planning view of the plant (view.planning_view: lane mouths,
    tape guards, hand-over time), which is what `pipeless run` executes (it passes the view
    itself) and what `bench plan` measures; a plant that already is a view stays as it is.

    When the router cannot fit some transit into its scheduled window, the recipe is
    scheduled again — with another solver seed and more room (alternately longer station
    hand-overs and longer transit windows) — and routed again, up to `retries` times;
    schedule.warnings say so. Every step is deterministic: the same recipe and plant give
    the same plan.

    from_state=True plans from where the plant's AGVs really stand (a resumed run; see
    start_state.py): get-out moves first, then the recipe from every AGV's home. `carried`
    (with from_state): agv -> start_state.Carried, the vessels the get-out moves first put
    back into storage.

    curves=False: every corner is turned in place (the 2015 strategy drives
    rotate–translate–rotate and cannot follow an arc); else the router may drive corners on
    arcs (curves.py).

    wall_limit_s: the wall time each scheduling may take (schedule.schedule)."""
    p = planning_view(plant) if view else plant
    # An AGV that starts docked where the recipe works (a spare put away in the mixer's lane)
    # is where a stopped run leaves one: plan from that state, its get-out move first.
    from_state = from_state or starts_in_a_work_lane(p)
    if not curves:
        p = replace(p, planning={**p.planning, "curves": False})
    notes = []
    attempts = []  # each routing attempt's failures and slowest group (reported in routes.attempts)
    tm = None
    get_out_failed = False
    for attempt in range(retries + 1):
        # Every attempt reuses the roadmap and the paths the previous ones found.
        if from_state:
            # Once a get-out move could not be timed beside the others, they go one by one.
            start = start_from_state(p, carried, one_by_one=get_out_failed)
            sched = start.combine(schedule(recipe, start.home, time_limit_s=time_limit_s, agvs=agvs, seed=attempt,
                                           wall_limit_s=wall_limit_s)
                                  if recipe.pieces else _nothing_left(start))
            tm = TravelModel(start.route, reuse=tm)
            routes = route(sched, start.route, tm)
        else:
            sched = schedule(recipe, p, time_limit_s=time_limit_s, agvs=agvs, seed=attempt, wall_limit_s=wall_limit_s)
            tm = TravelModel(p, reuse=tm)
            routes = route(sched, p, tm)
        attempts.append({"failures": len(routes.failures), "router_ms_max_group": round(routes.router_ms_max_group, 2),
                         "router_cpu_ms_max_group": round(routes.router_cpu_ms_max_group, 2)})
        if not routes.failures or attempt == retries:
            break
        notes.append(f"routing needed more room: {len(routes.failures)} transit(s) did not fit (attempt {attempt + 1})")
        get_out_failed = get_out_failed or any(".get_out" in f.split(":")[0] for f in routes.failures)
        # More room, alternately at the station hand-overs and in the transit windows.
        # Hand-overs first: most failures are an AGV arriving at a dock lane mouth while the
        # one that just undocked there is still in the way (measured on the demo with the
        # executor's longer lanes: clear_s 15 → 3–5 failures on every solver seed, 25 → none).
        planning = dict(p.planning)
        if attempt % 2 == 0:
            planning["clear_s"] = param(p, "clear_s") + 10.0
        else:
            planning["travel_slack"] = param(p, "travel_slack") * 1.3
            planning["travel_extra_s"] = param(p, "travel_extra_s") + 4.0
        p = replace(p, planning=planning)
    routes.attempts = attempts
    sched.warnings.extend(notes)
    if routes.failures:
        sched.warnings.append(f"{len(routes.failures)} transit(s) could not be routed collision-free; see routes.failures")
    return Plan(recipe.name, plant.name, sched, routes)
