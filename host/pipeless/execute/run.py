"""`pipeless run`: load, plan, build the (simulated or real) plant, execute, report.

    result = run_recipe("examples/recipes/demo.yaml")             # default simulated plant
    result = run_recipe(recipe, plant_path, strategy="classic", seed=3, faults="latency=100ms")
    result = run_recipe(None, resume="build/runs/run.jsonl")      # continue an interrupted run

On a simulated plant (every AGV URI sim://…) the loop is single-threaded and deterministic:
each tick steps every AGV client, then the camera (rendered from the simulator's ground
truth and localized by the real localizer), then the executor, then the simulator. On
hardware (any AGV URI not sim://) the same loop runs on the wall clock (Session): every
AGV's link from the plant file, the plant's camera source + calibration with the localizer
in the loop, the stations through plc-tcp — opened and checked by execute/hardware.py, which
names the resource and its plant-file line when one is missing. There is no ground truth
on hardware; figures come from the pose estimate. `pipeless sim serve --plant HW.yaml`
stands in for all of it (examples/plants/loopback.yaml, tests/e2e/test_hardware_loopback.py).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

from ..model.clock import plant_epoch, time_scale
from ..model.plant import Plant, PlantError, Pose
from ..planning.reach import load_plant
from ..planning.limit import physical_limit
from ..planning.plan import Plan, PlanFileError, make_plan, read_plan_file
from ..planning.recipe import Layer, Piece, Recipe, RecipeError, load_recipe
from ..planning.schedule import ScheduleError, StayerBlocksStation, layer_fills, select_agvs
from ..planning.start_state import Carried
from ..planning.view import planning_plant
from ..stations import driver_positions
from .actions import PlanError, build_actions
from .classic import ClassicExecutor
from .executor import ExecConfig, Executor
from .faults import FaultSpec, parse_faults, resume_faults
from .durable_stations import DurableStations
from .hardware import HardwareError, open_hardware
from .journal import Journal, JournalError, ResumeState, check_binding, file_sha256, load_resume_state
from .loop_guard import DEFAULT_OVERRUN_S, DeviceMeter, Metered, OverrunGuard
from .observer import RunObserver, RunView
from .resources import RunResources
from .result import RunResult
from .run_control import RunControl
from .sim_setup import SimSetupError, open_simulation, sim_camera_model
from .time_budget import read_records, time_budget

DT = 0.01
CAMERA_RATE_HZ = 5.0


class RunError(RuntimeError):
    """The run could not be set up. exit_code follows the CLI's rule: 2 bad files or
    options, 1 planning failed, 3 the AGVs, camera or PLC could not be reached."""

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def _abandon(journal: Journal, fresh: bool, t: float, message: str) -> None:
    """End a run that failed during set-up: a fresh run's journal is deleted (nothing ran,
    nothing to resume); a resumed run's journal records why the resume failed."""
    if fresh:
        journal.discard()
        return
    journal.write("end", t, status="failed", message=message)
    journal.close()


def _abandon_interrupted(journal: Journal, fresh: bool) -> None:
    """A run interrupted before it started: a fresh run's journal is deleted; a resumed run's
    is left as it was, so it can still be resumed."""
    if fresh:
        journal.discard()
    else:
        journal.close()


def _interrupted_in_set_up(rig, journal: Journal, fresh: bool) -> None:
    """Ctrl-C between opening the plant and the run loop: STOP to every AGV, the session and
    the devices closed, the journal as `_abandon_interrupted` leaves it."""
    try:
        _stop_now(rig.session)
        rig.session._hooks.clear()   # closing ticks the session: no executor step after this
        rig.close()
    finally:
        _abandon_interrupted(journal, fresh)


def _default_journal(recipe: Path) -> Path:
    """build/runs/RECIPE-TIME.jsonl under the current directory (the package may be
    installed anywhere, so the journal goes where the user runs it)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = Path.cwd() / "build" / "runs" / f"{recipe.stem}-{stamp}.jsonl"
    n = 1
    while path.exists():  # runs started within the same second each get their own
        n += 1
        path = path.with_name(f"{recipe.stem}-{stamp}-{n}.jsonl")
    return path


def remaining_recipe(recipe: Recipe, done: set[tuple[str, int]]) -> tuple[Recipe, dict[str, int]]:
    """The recipe minus finished layers, and per piece the index of its first remaining layer.

    Layers keep their original numbers through `offsets` (the planner numbers from 0)."""
    pieces, offsets = [], {}
    for p in recipe.pieces:
        left = [i for i in range(len(p.layers)) if (p.name, i) not in done]
        if not left:
            continue
        first = left[0]
        if left != list(range(first, len(p.layers))):
            raise RunError(f"journal: piece {p.name} has finished layers after unfinished ones")
        offsets[p.name] = first
        pieces.append(Piece(p.name, tuple(p.layers[first:])))
    return Recipe(recipe.name, pieces, recipe.source, {}), offsets


def _plan(recipe: Recipe, plant: Plant, time_limit_s: float, agvs=None, from_state: bool = False,
          carried: dict | None = None, curves: bool = True):
    """Schedule + routes. Exchanges are decided at run time from telemetry, so the plan is
    made as if every battery were full. from_state: the AGVs stand where a previous run
    left them; the plan first gets them out of the way and the `carried` vessels back into
    storage (planning/start_state.py). curves: corners may be driven on arcs (not for the
    classic strategy, which turns in place)."""
    return make_plan(recipe, planning_plant(plant), time_limit_s=time_limit_s, agvs=agvs, from_state=from_state,
                     carried=carried, curves=curves)


def run_recipe(recipe_path: str | Path | None, plant_path: str | Path | None = None, *,
               strategy: str = "event", seed: int = 0, faults: str | FaultSpec | None = None,
               report_dir: str | Path | None = None, resume: str | Path | None = None,
               firmware: str = "sil", journal_path: str | Path | None = None,
               time_limit_s: float = 10.0, vision: bool = True,
               on_progress: Callable[[dict], None] | None = None,
               max_plant_s: float | None = None, stop_after_plant_s: float | None = None,
               camera_rate_hz: float = CAMERA_RATE_HZ, use_agvs=None, realtime: bool = False,
               control: RunControl | None = None, observers: Sequence[RunObserver] = (),
               force: bool = False, overrun_s: float = DEFAULT_OVERRUN_S,
               plan_path: str | Path | None = None) -> RunResult:
    """Run a recipe end to end; see the module docstring. Raises RunError for setup problems
    (also when the journal path holds an unfinished run and not `force`).
    control: a RunControl through which others may stop the run (like Ctrl-C).
    use_agvs: which AGVs get work, as planning.schedule.select_agvs takes it (None: every
    non-spare one); a resumed run keeps the interrupted run's choice. `realtime` paces a
    simulated plant to the wall clock (hardware always runs on it); `control` takes the
    operator's pause/resume/stop; `observers` see every tick. `plan_path`: execute this plan
    file (`pipeless plan --out`) instead of planning, if it was made for this recipe and plant."""
    control = control or RunControl()
    wall0 = time.perf_counter()
    state = _load_resume(resume)
    if state is not None:
        recipe_path, plant_path, strategy, seed, firmware, use_agvs, faults = _resumed_settings(
            state, recipe_path, plant_path, use_agvs, faults)
    plant, recipe = _load_inputs(recipe_path, plant_path, resume, state)
    fs = faults if isinstance(faults, FaultSpec) else parse_faults(faults)
    if strategy not in ("event", "classic"):
        raise RunError(f"--strategy {strategy!r}: use event or classic")
    _check_agv_options(plant, fs, use_agvs)
    given_plan, use_agvs = _read_plan(plan_path, recipe, plant, strategy, state, use_agvs)
    if plant.is_simulated and vision:
        try:  # the camera file the plant names, before anything is planned or written
            sim_camera_model(plant)
        except SimSetupError as exc:
            raise RunError(str(exc), exit_code=exc.exit_code) from None

    all_layers = {(p.name, i): dict(layer.colours) for p in recipe.pieces for i, layer in enumerate(p.layers)}
    done_layers = set(state.finished_layers) if state else set()
    todo, offsets = remaining_recipe(recipe, done_layers)

    journal = _open_journal(state, resume, journal_path, report_dir, recipe, fs, done_layers,
                            dict(recipe=str(Path(recipe_path).absolute()),
                                 plant=str(Path(plant_path).absolute()) if plant_path else None,
                                 recipe_sha256=file_sha256(recipe.source),
                                 plant_sha256=file_sha256(plant.source),
                                 strategy=strategy, seed=seed, firmware=firmware, agvs=use_agvs,
                                 faults_spec=faults if isinstance(faults, str) else None), force)

    # World state at the start (fresh, or where the journal left it).
    plant_run = _plant_at_resume(plant, state) if state else plant
    vessels, slots = _initial_vessels(recipe, plant, state)

    if not todo.pieces:
        journal.write("end", 0.0, status="completed", message="all pieces were already finished")
        journal.close()
        return _result(recipe_path, plant, strategy, seed, "completed", "all pieces were already finished",
                       None, all_layers, done_layers, wall0, 0.0, journal, fs, state)
    ex_cfg = ExecConfig(exchange_below_pct=plant.exchange_below_pct)
    rig = _open_resources(plant_run, fs, journal, state, seed=seed, firmware=firmware, vision=vision,
                          camera_rate_hz=camera_rate_hz, realtime=realtime)
    # From here to the run loop a Ctrl-C ends the run as one while planning does: nothing has
    # moved yet, so the robots are stopped and closed, a fresh run's journal deleted and a
    # resumed run's kept as it was (it can still be resumed).
    try:
        guard = None if plant.is_simulated else _guard_devices(rig, overrun_s)
        rig.driver = DurableStations(rig.driver, journal)
        session, agvs, vision_loop = rig.session, rig.agvs, rig.vision_loop

        ex_box: list = []
        feed_camera = _camera_feed(vision_loop, agvs, ex_box)

        # Resume: a vessel that was on an AGV goes on with its layer (the fills not done, the
        # mixer) and into storage as the plan's first moves (planning/start_state.py), which
        # finishes its layer, so the recipe is planned without it, while done_layers counts
        # it only once it is down.
        carried, skip_steps = _carried(state, plant, done_layers, recipe) if state else ({}, {})
        finishing = {(c.piece, c.layer) for c in carried.values() if c.finishes_layer}
        if finishing:
            todo, offsets = remaining_recipe(recipe, done_layers | finishing)

        plan, actions = _plan_actions(todo, plant_run, plant.hardening_s, time_limit_s, use_agvs, offsets,
                                      journal, session, state is not None, carried, curves=_curves(strategy, plant),
                                      given=given_plan)
        sched = plan.schedule
        ex = _make_executor(strategy, plant, actions, rig, journal, ex_cfg, state, skip_steps,
                            dict(truth=rig.truth, vessels=vessels, slots=slots, layers_done=done_layers,
                                 recipe_layers=all_layers, positions=driver_positions(plant.stations_driver),
                                 on_progress=None if on_progress is None else
                                 (lambda p: on_progress({**p, "planned_s": sched.makespan})), control=control))
        ex_box.append(ex)

        held = [0.0]  # plant time under the operator's pause (not counted against the limit)
        session.add_hook(_run_hook(rig, ex, journal, fs, feed_camera, observers, guard, held))
        for obs in observers:
            obs.on_start(RunView(plant=plant_run, plan=plan, executor=ex, agvs=agvs, vision=vision_loop,
                                 journal_path=journal.path, control=control))
    except KeyboardInterrupt:
        _interrupted_in_set_up(rig, journal, fresh=state is None)
        raise RunError("interrupted before the run started; no AGV was moved", exit_code=130) from None
    limit = max_plant_s if max_plant_s is not None else max(600.0, 4.0 * sched.makespan + 300.0)
    interrupted, plant_s, loop_wall, link = _drive(rig, ex, journal, limit, stop_after_plant_s, control, held,
                                                   guard)
    status = "interrupted" if interrupted else ex.status
    message = (f"interrupted at t={plant_s + (state.t if state else 0):.1f} s; resume with "
               f"`pipeless run --resume {journal.path}`") if interrupted else ex.message
    journal.close()
    res = _result(recipe_path, plant, strategy, seed, status, message, ex, all_layers, ex.layers_done,
                  wall0, plant_s, journal, fs, state, sched=sched, link=link, vision_loop=vision_loop,
                  loop_wall=loop_wall)
    if state is None and not interrupted:
        _add_after_run_figures(res, ex, journal, recipe, plant_run, time_limit_s, use_agvs, plant_s)
    elif not interrupted:
        # The limit of what this run had left to do, from where the AGVs stood.
        _add_limit(res, todo, planning_plant(plant_run), time_limit_s, use_agvs, from_state=True, carried=carried,
                   since_s=state.t)
    if guard is not None:
        res.devices = guard.meter.figures()
        res.worst_tick_ms = round(1000 * guard.worst_tick_s, 2)
    if report_dir is not None and not interrupted:
        from ..report import write_report   # matplotlib loads only when a report is asked for
        res.report = str(write_report(res, plant, Path(report_dir)))
    for obs in observers:
        obs.on_end(res)
    return res


def _add_after_run_figures(res: RunResult, ex: Executor, journal: Journal, recipe: Recipe, plant_run: Plant,
                           time_limit_s: float, use_agvs, plant_s: float) -> None:
    """The physical limit and the time budget of a whole (not resumed) run: computed after
    the run, so the robots never wait for them."""
    _add_limit(res, recipe, planning_plant(plant_run), time_limit_s, use_agvs)
    if journal.path and ex.started_at is not None:
        res.time_budget = time_budget(read_records(journal.path), ex.started_at,
                                      ex.ended_at if ex.ended_at is not None else plant_s)


def _camera_feed(vision_loop, agvs: dict, ex_box: list) -> Callable[[float], None]:
    """Camera fixes of this tick to the executor once there is one (`ex_box`), before that
    straight to each AGV's pose estimate."""

    def feed_camera(now: float) -> None:
        if vision_loop is not None:
            for fix in vision_loop.step(now):
                if ex_box:
                    ex_box[0].on_camera(fix.agv, fix.t_capture, fix.pose)
                else:
                    rt_ = agvs.get(fix.agv)
                    if rt_ is not None:
                        rt_.est.on_camera(fix.t_capture, fix.pose)

    return feed_camera


def _curves(strategy: str, plant: Plant) -> bool:
    """Whether the plan may drive corners on arcs: not for the classic strategy (it turns
    in place, as the 2015 system did) nor with a VDA 5050 vehicle in the fleet (its bridge
    drives straight edges from node to node, stopping at each: an arc would become short
    chords, each with a stop and a turn)."""
    return strategy == "event" and not any(a.uri.startswith("vda5050://") for a in plant.agvs)


def _plan_actions(todo: Recipe, plant_run: Plant, hardening_s: float, time_limit_s: float, use_agvs,
                  offsets: dict[str, int], journal: Journal, session, resumed: bool, carried: dict,
                  curves: bool = True, given: Plan | None = None):
    """Plan what is left to do from where the AGVs stand (or take the `given` plan), journal
    the plan, and turn it into per-role actions; a failure ends the set-up (RunError, exit 1)
    with the session closed."""
    try:
        plan = given if given is not None else _plan(todo, plant_run, time_limit_s, use_agvs, from_state=resumed,
                                                     carried=carried, curves=curves)
    except KeyboardInterrupt:  # Ctrl-C while planning: nothing moved, a fresh run leaves nothing
        _abandon_interrupted(journal, not resumed)
        session.close()
        raise RunError("interrupted while planning; no AGV was moved", exit_code=130) from None
    except Exception as exc:  # planning errors of any kind end setup with a message
        _abandon(journal, not resumed, session.now, f"planning failed: {exc}")
        session.close()
        bad_input = isinstance(exc, StayerBlocksStation)  # the plant file, as in plan
        raise RunError(f"planning failed: {exc}", exit_code=2 if bad_input else 1) from None
    _restore_sigint()
    _renumber_layers(plan, offsets)
    _journal_plan(journal, plan, session.now)
    try:
        actions = build_actions(plan, hardening_s)
    except PlanError as exc:
        _abandon(journal, not resumed, session.now, f"plan not executable: {exc}")
        session.close()
        raise RunError(f"plan not executable: {exc}", exit_code=1) from None
    return plan, actions


def _read_plan(plan_path, recipe: Recipe, plant: Plant, strategy: str, state, use_agvs):
    """The plan file of `--plan` checked against this run (None without one), and the AGVs
    that get work: the plan's own choice, which --agvs may only repeat."""
    if plan_path is None:
        return None, use_agvs
    if state is not None:
        raise RunError(f"--plan {plan_path}: a resumed run plans from where the robots stand; give "
                       "--resume without --plan", exit_code=2)
    try:
        plan = read_plan_file(plan_path, recipe, plant, curves=_curves(strategy, plant))
    except PlanFileError as exc:
        raise RunError(str(exc), exit_code=2) from None
    planned = plan.inputs.get("agvs")
    if use_agvs is not None and use_agvs != planned:
        raise RunError(f"--agvs {use_agvs}: the plan {plan_path} was made for --agvs {planned}; give the same "
                       "or none", exit_code=2)
    return plan, planned


def _load_resume(resume) -> ResumeState | None:
    """The interrupted run's state from its journal (None for a fresh run)."""
    if resume is None:
        return None
    try:
        state = load_resume_state(resume)
    except JournalError as exc:
        raise RunError(str(exc)) from None
    if state.completed:
        raise RunError(f"{resume}: that run already completed; nothing to resume")
    return state


def _resumed_settings(state: ResumeState, recipe_path, plant_path, use_agvs, faults):
    """A resumed run's settings: the interrupted run's, except the files and AGVs given
    again; its radio and camera faults unless others are given (faults.py)."""
    cfg = state.run
    return (recipe_path or cfg.recipe, plant_path if plant_path is not None else cfg.plant,
            cfg.strategy, cfg.seed, cfg.firmware, use_agvs if use_agvs is not None else cfg.agvs,
            resume_faults(cfg.faults_spec) if faults is None else faults)


def _load_inputs(recipe_path, plant_path, resume, state: ResumeState | None) -> tuple[Plant, Recipe]:
    """The plant and the recipe, validated; on a resume, the same files the journal is bound to."""
    if recipe_path is None:
        raise RunError("no recipe given")
    try:
        plant = load_plant(plant_path)
        recipe = load_recipe(recipe_path, plant)
    except (PlantError, RecipeError) as exc:
        raise RunError(f"{resume}: the run it records cannot be loaded again: {exc}" if state else str(exc)) from None
    if state is not None:
        try:
            check_binding(state, recipe.source, plant.source, resume)
        except JournalError as exc:
            raise RunError(str(exc)) from None
    return plant, recipe


def _journal_plan(journal: Journal, plan, now: float) -> None:
    """The plan record: the schedule's tasks without its transits."""
    sched = plan.schedule
    journal.write("plan", now, makespan=sched.makespan, agvs=list(sched.agvs),
                  route_failures=list(getattr(plan.routes, "failures", []) or []),
                  tasks=[{"id": t.id, "kind": t.kind, "piece": t.piece, "layer": t.layer,
                          "station": t.station, "agv": t.agv, "start": t.start, "end": t.end}
                         for t in sched.tasks if t.kind != "travel"])


def _make_executor(strategy: str, plant: Plant, actions, rig: RunResources, journal: Journal,
                   ex_cfg: ExecConfig, state: ResumeState | None, skip_steps: dict, common: dict) -> Executor:
    """The strategy's executor over the plan's roles, continuing a resumed run's steps and
    hardening. Every role is the AGV of its name: a resumed plan starts from where each
    physical AGV stands (planning/start_state.py), whatever roles a battery exchange had
    swapped before."""
    agvs = rig.agvs
    roles = {role: role for role in actions if role in agvs}
    kind = Executor if strategy == "event" else ClassicExecutor
    ex = kind(plant, actions, agvs, roles, rig.driver, journal, ex_cfg, **common)
    ex.skip_steps = skip_steps
    if state:
        # Hardening that was running when the run stopped continues on the new time line.
        for key, t_old in state.layer_done_t.items():
            ex.store_done_at[key] = t_old - state.t
    return ex


def _run_hook(rig: RunResources, ex: Executor, journal: Journal, fs: FaultSpec, feed_camera,
              observers: Sequence[RunObserver], guard: OverrunGuard | None, held: list[float]):
    """What the session runs every tick after stepping the clients: injected link kills,
    camera fixes, the executor, the observers, and the overrun guard's verdict."""
    session = rig.session
    kills = sorted(fs.kill_link, key=lambda k: k[1])

    def hook(now: float) -> None:
        while kills and now >= kills[0][1]:
            name, _t = kills.pop(0)
            rig.kill_link(name)
            ex.metrics.killed[name] = now
            journal.write("event", now, agv=name, code="FAULT_KILL_LINK")
        feed_camera(now)
        ex.step(now)
        if ex.operator_hold:
            held[0] += session.dt
        for obs in observers:
            obs.on_tick(now)
        if guard is not None:
            over = guard.end()
            if over is not None:   # every AGV has been sent STOP already
                journal.write("event", now, code="LOOP_OVERRUN", device=over.device,
                              tick_ms=round(1000 * over.tick_s, 1), device_ms=round(1000 * over.device_s, 1))
                ex.stop(now, "stopped", f"{over.describe()}; every AGV was sent STOP. Fix the device, "
                                        f"then continue with `pipeless run --resume {journal.path}`")

    return hook


def _add_limit(res: RunResult, recipe: Recipe, view: Plant, time_limit_s: float, agvs, from_state: bool = False,
               carried: dict | None = None, since_s: float = 0.0) -> None:
    """The run's physical limit (planning/limit.py) and, for a completed run, makespan / limit.
    A resumed run (from_state, `carried` as it was planned) is measured from `since_s`, where
    it resumed: the limit is that of the work it had left."""
    try:
        lim = physical_limit(recipe, view, time_limit_s=time_limit_s, agvs=agvs, from_state=from_state,
                             carried=carried)
    except ScheduleError as exc:
        # The plan itself was found, so only a too short time limit gets here.
        res.limit = {"limit_s": None, "why_none": f"the limit's schedule was not found: {exc}"}
        return
    res.limit_s, res.limit = lim.limit_s, lim.to_dict()
    if res.completed and lim.limit_s > 0:
        res.limit_ratio = round((res.makespan_s - since_s) / lim.limit_s, 4)


def _check_agv_options(plant: Plant, fs: FaultSpec, agvs) -> None:
    """--faults kill-link and --agvs name AGVs the plant has."""
    agv_names = [a.name for a in plant.agvs]
    for name, _ in fs.kill_link:
        if name not in agv_names:
            raise RunError(f"--faults kill-link={name}: no AGV named {name!r} in plant {plant.name!r} "
                           f"(it has {', '.join(agv_names)})")
    if agvs is not None:
        # The scheduler's own selection: only AGVs that may be moved, names the plant has.
        try:
            select_agvs(plant, agvs)
        except ScheduleError as exc:
            flag = agvs if isinstance(agvs, int) else ",".join(agvs)
            raise RunError(f"--agvs {flag}: {exc}") from None
        except KeyError:
            raise RunError(f"--agvs {','.join(agvs)}: plant {plant.name!r} has {', '.join(agv_names)}") from None


def _open_journal(state: ResumeState | None, resume, journal_path, report_dir, recipe: Recipe,
                  fs: FaultSpec, done_layers: set, settings: dict, force: bool) -> Journal:
    """A new journal that starts with the run's settings, or the interrupted one continued.
    An unfinished run's journal is not overwritten unless `force`."""
    if state is not None:
        journal = Journal.append_to(resume)
        journal.t_offset = state.t
        journal.write("resume", 0.0, from_t=state.t, torn_tail=state.torn_tail,
                      layers_done=len(done_layers))
        return journal
    jp = Path(journal_path) if journal_path else (
        Path(report_dir) / "journal.jsonl" if report_dir else _default_journal(Path(settings["recipe"])))
    try:
        journal = Journal.create(jp, force=force, flag="--journal" if journal_path else "--report")
    except JournalError as exc:
        raise RunError(str(exc)) from None
    journal.write("run", 0.0, **settings, faults=fs.as_dict(), pieces=[p.name for p in recipe.pieces],
                  layers=[[p.name, i] for p in recipe.pieces for i in range(len(p.layers))])
    return journal


def _open_resources(plant: Plant, fs: FaultSpec, journal: Journal, state: ResumeState | None, *,
                    seed: int, firmware: str, vision: bool, camera_rate_hz: float,
                    realtime: bool = False) -> RunResources:
    """The hardware the plant file names (wall clock, no ground truth), or the simulator."""
    if not plant.is_simulated:
        return _open_hardware(plant, fs, journal, vision, fresh=state is None)
    battery = {n: pct for n, pct in (state.battery.items() if state else ()) if pct}
    try:
        return open_simulation(plant, fs, seed=seed, firmware=firmware, dt=DT, battery=battery,
                               on_command=lambda s, agv, name, fields: journal.write(
                                   "cmd", s.now, agv=agv, cmd=name, **fields),
                               vision=vision, camera_rate_hz=camera_rate_hz, realtime=realtime)
    except SimSetupError as exc:
        _abandon(journal, state is None, 0.0, str(exc))
        raise RunError(str(exc), exit_code=exc.exit_code) from None
    except KeyboardInterrupt:
        _abandon_interrupted(journal, state is None)
        raise RunError("interrupted while starting the simulated plant; no AGV was moved", exit_code=130) from None


def _drive(rig: RunResources, ex: Executor, journal: Journal, limit_s: float,
           stop_after_plant_s: float | None, control: RunControl | None = None,
           held: tuple[float] | list[float] = (0.0,),
           guard: OverrunGuard | None = None) -> tuple[bool, float, float, dict]:
    """The run loop: tick the session (which steps the clients, the hook with the executor,
    and the simulator or the wall clock) until the executor is done, the plant-time limit
    (not counting `held[0]`, the time under the operator's pause) passes or the user
    interrupts. Returns (interrupted, plant s, loop wall s, link stats); the robots are
    stopped and the devices closed whatever happens."""
    session = rig.session
    t_start = session.now
    session.restart_pacing()
    loop_wall0 = time.perf_counter()
    interrupted = False
    try:
        while not ex.done:
            if control is not None and control.stop_reason is not None:
                raise KeyboardInterrupt   # the same end as Ctrl-C
            if guard is not None:
                guard.begin()   # (the hook ends the tick's measure, before the pacing sleep)
            session.tick()
            if stop_after_plant_s is not None and session.now - t_start >= stop_after_plant_s:
                interrupted = True  # a simulated power cut (tests): no end record
                break
            if session.now - t_start - held[0] > limit_s:
                ex.stop(session.now, "failed", f"the run did not finish within {limit_s:.0f} s of plant time")
    except KeyboardInterrupt:
        interrupted = True
        _stop_now(session)   # on the wire before the journal's fsync, which may take a while
        why = control.stop_reason if control is not None and control.stop_reason else "interrupted by the user"
        journal.write("end", session.now, status="interrupted",
                      message=f"{why}; continue with `pipeless run --resume {journal.path}`")
    finally:
        link = session.stats()
        # The run is over: closing stops moving robots by ticking the session, and that
        # must not step the executor (or journal anything) after the end record.
        session._hooks.clear()
        session.close()
        rig.close_devices()
    return interrupted, session.now - t_start, time.perf_counter() - loop_wall0, link


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _guard_devices(rig: RunResources, overrun_s: float) -> OverrunGuard:
    """Time every call the loop makes into a device (AGV links, camera, PLC) and guard each
    tick: longer than `overrun_s` and every AGV is sent STOP."""
    meter = DeviceMeter()
    for c in rig.session.clients.values():
        c.transport = Metered(c.transport, meter, f"AGV link {c.uri}")
    if rig.vision_loop is not None:
        src = rig.vision_loop.source
        rig.vision_loop.source = Metered(src, meter, f"camera {getattr(src, 'url', rig.camera.source)}")
    plc = rig.driver
    name = f"PLC {plc.host}:{plc.port}" if hasattr(plc, "host") else f"stations ({plc.name})"
    rig.driver = Metered(plc, meter, name)
    return OverrunGuard(meter, lambda: _stop_all(rig.session), overrun_s)


def _stop_all(session) -> None:
    """STOP to every AGV now (the overrun guard: the loop can no longer be trusted to steer)."""
    for c in session.clients.values():
        if c.connected:
            try:
                c.stop()
            except Exception:  # noqa: BLE001 - stopping is best effort; the watchdog is the backstop
                pass


def _stop_now(session) -> None:
    """STOP to every AGV and out on its link in this instant, not at the next tick: the run
    ends, and a stop must not wait for the journal or the devices to close."""
    _stop_all(session)
    for c in session.clients.values():
        try:
            c.step(session.now)
        except Exception:  # noqa: BLE001 - best effort; session.close() retries until acked
            pass


def _restore_sigint() -> None:
    """Every way of being told to stop ends the run like Ctrl-C: KeyboardInterrupt in the
    run loop, which stops the robots and writes the journal's end record. OR-Tools' solver
    leaves SIGINT at the OS default, so Ctrl-C would kill the process without either: give
    SIGINT back to Python. SIGTERM (kill, a service manager) and SIGHUP (the terminal went
    away) would kill it the same way: they raise KeyboardInterrupt too."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    signal.signal(signal.SIGHUP, _raise_interrupt)


def _open_hardware(plant: Plant, fs: FaultSpec, journal: Journal, vision: bool, fresh: bool):
    """Open the hardware plant's AGV links, camera and PLC (execute/hardware.py); a missing
    resource ends the run before anything moved, with the resource and its plant-file line."""

    def fail(message: str, exit_code: int) -> RunError:
        _abandon(journal, fresh, 0.0, message)
        return RunError(message, exit_code)

    if fs.any:
        raise fail("--faults injects faults into the simulator; a hardware plant has none to inject into", 2)
    box: list = []

    def on_command(agv: str, name: str, fields: dict) -> None:
        journal.write("cmd", box[0].now if box else 0.0, agv=agv, cmd=name, **fields)

    try:
        hw = open_hardware(plant, on_command=on_command, dt=DT, vision=vision)
    except HardwareError as exc:
        raise fail(str(exc), 3) from None
    except KeyboardInterrupt:
        raise fail("interrupted while connecting to the hardware; nothing was started", 130) from None
    box.append(hw.session)
    # Wall-clock anchor of this run's time line, so plant times can be matched with
    # outside records (a loopback server's ground truth, lab notes, camera recordings).
    now = hw.session.now
    journal.write("hardware", now, wall_epoch=round(plant_epoch() - now - journal.t_offset, 4),
                  time_scale=time_scale(), agvs={a.name: a.uri for a in plant.agvs},
                  camera=None if hw.camera is None else str(hw.camera.source),
                  stations=plant.stations_driver)
    return hw


def _carried(state: ResumeState, plant: Plant, done_layers: set, recipe: Recipe) -> tuple[dict, dict]:
    """From the journal: agv -> Carried for every vessel that was on an AGV (its layer goes
    on from the fills not done yet: planning/start_state.py), and per other layer under way
    the fills done before the interruption (skipped when the new plan reaches them, so no
    paint is poured twice)."""
    names = {a.name for a in plant.agvs}
    layers = {}
    for key in sorted(state.in_progress):
        if key not in done_layers:
            layers.setdefault(key[0], key[1])
    carried = {}
    for piece, v in state.vessels.items():
        at = str(v.get("at", ""))
        if not at.startswith("agv:") or at[4:] not in names:
            continue
        layer = layers.get(piece)
        if layer is None:  # picked up, no step journaled yet: its first layer not done
            layer = next((i for i in range(10**6) if (piece, i) not in done_layers))
        prog = state.in_progress.get((piece, layer))
        done = prog.steps_done if prog is not None else set()
        mixed = any(op == "mix" for op, _st in done)
        fills = layer_fills(plant, _layer_colours(recipe, piece, layer), f"piece {piece!r} layer {layer + 1}")
        left = tuple((st, op_s, ml) for st, op_s, ml in fills if ("fill", st) not in done)
        carried[at[4:]] = Carried(piece, layer, mixed, None if mixed else left)
    finishing = {(c.piece, c.layer) for c in carried.values() if c.finishes_layer}
    skip = {key: {(op, st) for op, st in prog.steps_done if op == "fill"}
            for key, prog in state.in_progress.items() if key not in done_layers and key not in finishing}
    return carried, skip


def _layer_colours(recipe: Recipe, piece: str, layer: int) -> dict[str, float]:
    p = next(p for p in recipe.pieces if p.name == piece)
    return dict(p.layers[layer].colours)


def _renumber_layers(plan, offsets: dict[str, int]) -> None:
    """The plan numbers each piece's remaining layers from 0; restore the recipe's numbers."""
    if not any(offsets.values()):
        return
    for t in plan.schedule.tasks:
        # (a resume's put-back of a vessel is numbered as the journal numbers it)
        if t.piece in offsets and t.layer is not None and not t.detail.get("get_out"):
            t.layer = t.layer + offsets[t.piece]


def _plant_at_resume(plant: Plant, state: ResumeState) -> Plant:
    """The plant with every AGV where the journal last saw it (docked ones at their station).
    One without a park pose gets the start pose of the plant file as its home: where the lab
    put it is a place that blocks no lane, and the resumed plan needs somewhere to take it."""

    agvs = []
    for a in plant.agvs:
        if a.park is None and a.start_docked is None and a.movable:
            a = replace(a, park=a.start)
        docked = state.docked_at.get(a.name, a.start_docked if a.name not in state.truth else None)
        p = state.truth.get(a.name) or state.poses.get(a.name)
        if docked:
            agvs.append(replace(a, start_docked=docked))
        elif p is not None:
            agvs.append(replace(a, start=Pose(*p), start_docked=None))
        else:
            agvs.append(a)
    return replace(plant, agvs=agvs)


def _initial_vessels(recipe: Recipe, plant: Plant, state: ResumeState | None):
    cap = max(1, max((s.capacity for s in plant.of_type("storage")), default=6))
    slots = {p.name: (i % cap) + 1 for i, p in enumerate(recipe.pieces)}
    vessels = {p.name: {"at": "storage", "slot": slots[p.name]} for p in recipe.pieces}
    if state:
        for piece, v in state.vessels.items():
            if piece in vessels:
                vessels[piece] = dict(v)
    return vessels, slots


def _result(recipe_path, plant, strategy, seed, status, message, ex, all_layers, done_layers, wall0,
            plant_s, journal, fs, state, sched=None, link=None, vision_loop=None,
            loop_wall=None) -> RunResult:
    pieces = {}
    for (p, layer) in all_layers:
        pieces.setdefault(p, []).append(layer)
    pieces_done = sum(1 for p, ls in pieces.items() if all((p, x) in done_layers for x in ls))
    hos = [] if ex is None else ex.handovers
    ho_dicts = [{"agv": h.agv, "role": h.role, "station": h.station, "t": round(h.t, 2),
                 "pos_mm": None if h.pos_mm is None else round(h.pos_mm, 2),
                 "head_deg": None if h.head_deg is None else round(h.head_deg, 3),
                 "est_pos_mm": round(h.est_pos_mm, 2), "est_head_deg": round(h.est_head_deg, 3),
                 "within": h.within, "attempt": h.attempt} for h in hos]
    worst_p = max(((h.pos_mm if h.pos_mm is not None else h.est_pos_mm) for h in hos), default=0.0)
    worst_h = max(((h.head_deg if h.head_deg is not None else h.est_head_deg) for h in hos), default=0.0)
    wall = time.perf_counter() - wall0
    t_offset = state.t if state else 0.0
    ended = ex.ended_at if ex is not None and ex.ended_at is not None else plant_s
    makespan = t_offset + (ended - (ex.started_at or 0.0) if ex is not None else 0.0)
    res = RunResult(
        recipe=str(recipe_path), plant=plant.name, strategy=strategy, seed=seed, status=status,
        message=message, completed=status == "completed" and pieces_done == len(pieces),
        makespan_s=round(makespan, 2), planned_makespan_s=float(sched.makespan) if sched else 0.0,
        pieces_done=pieces_done, pieces_total=len(pieces), layers_done=len(done_layers),
        layers_total=len(all_layers),
        min_sep_mm=round(ex.metrics.min_sep, 1) if ex is not None and math.isfinite(ex.metrics.min_sep) else math.inf,
        min_sep_pair=list(ex.metrics.min_sep_pair) if ex is not None and ex.metrics.min_sep_pair else None,
        collisions=0 if ex is None else ex.metrics.collisions, handovers=ho_dicts,
        worst_pos_mm=round(worst_p, 2), worst_heading_deg=round(worst_h, 3),
        handovers_within=sum(1 for h in hos if h.within), wall_s=round(wall, 2),
        # Plant seconds per wall second of the execution loop (planning and setup excluded;
        # they are in wall_s).
        realtime_factor=round(plant_s / (loop_wall or wall), 2) if (loop_wall or wall) > 0 else 0.0,
        journal=str(journal.path) if journal.path else None, resumed=state is not None,
        exchanges=[] if ex is None else list(ex.exchanges), link=link or {},
        vision=vision_loop.stats() if vision_loop else {},
        stop_latency_s={} if ex is None else ex.metrics.link_death.stop_cmd_latency(),
        rest_latency_s={} if ex is None else ex.metrics.link_death.rest_latency(),
        stopped_latency_s={} if ex is None else ex.metrics.link_death.stopped_latency(),
        link_death={} if ex is None else ex.metrics.link_death.figures(),
        faults=fs.as_dict())
    if ex is not None:
        errs: dict[str, list[float]] = {}
        for _t, n, e in ex.metrics.pose_errors:
            errs.setdefault(n, []).append(e)
        res.pose_error_mm = {n: round(sum(v) / len(v), 2) for n, v in errs.items()}
        res.series = {"trajectories": ex.metrics.trajectories, "tasks": ex.task_log,
                      "planned": [] if sched is None else [
                          {"id": t.id, "kind": t.kind, "station": t.station, "agv": t.agv,
                           "start": t.start, "end": t.end} for t in sched.tasks],
                      "battery": {n: rt.battery for n, rt in ex.agvs.items()},
                      "pose_errors": ex.metrics.pose_errors, "t_offset": t_offset}
    return res
