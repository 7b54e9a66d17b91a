"""`pipeless run RECIPE`: execute a recipe on the (default: simulated) plant.

Exit codes (the rule of every command): 0 completed · 1 the run stopped or failed (message
says why; the journal can be resumed) · 2 bad input (recipe, plant, faults, journal) · 3 the
AGVs, camera or PLC could not be reached · 130 interrupted (resumable).
The journal's format is documented in pipeless/execute/journal.py.
"""

from __future__ import annotations

import sys

import click

from .common import (AGVS_HELP, EXIT_FAILED, EXIT_INTERRUPTED, PLANT_HELP, TIME_LIMIT, TIME_LIMIT_HELP,
                     apply_clock, bad_input, clock_option, emit_json, output_dir, output_file, parse_agvs)


class _Progress:
    """Progress in plain words: pieces, layers, each AGV's doing, plant time against the
    plan and the time left in plant and wall time (a live table on a terminal)."""

    def __init__(self, quiet: bool) -> None:
        import time

        self.quiet = quiet
        self.live = None
        self.last = -1e9
        self.wall0 = time.perf_counter()
        self.t0: float | None = None
        if not quiet and sys.stderr.isatty():
            from rich.console import Console
            from rich.live import Live
            self.live = Live(console=Console(stderr=True), refresh_per_second=4, transient=True)
            self.live.start()

    def headline(self, p: dict) -> str:
        import time

        t = p["t"]
        if self.t0 is None:
            self.t0 = t
        planned = p.get("planned_s")
        head = f"plant time {t:.0f} s" + (f" of {planned:.0f} s planned" if planned else "")
        if planned and t > self.t0 + 1.0:
            left = max(0.0, planned - t)
            rate = (t - self.t0) / max(1e-6, time.perf_counter() - self.wall0)  # plant s per wall s
            head += f" · about {_duration(left)} left (wall {_duration(left / rate)})"
        head += (f" · pieces finished {p['pieces_done']}/{p['pieces_total']} · layers finished "
                 f"{p['layers_done']}/{p['layers_total']}")
        if p.get("paused"):
            head += f" · paused for the battery exchange of {p['paused']}"
        return head

    def __call__(self, p: dict) -> None:
        if self.quiet:
            return
        if self.live is not None:
            from rich.table import Table
            t = Table(title=self.headline(p))
            for col in ("role", "AGV", "battery", "vessel", "doing"):
                t.add_column(col)
            for role, a in p["agvs"].items():
                bat = "" if a["battery"] is None else f"{a['battery']:.0f}%"
                t.add_row(role, a["agv"], bat, a["vessel"] or "", a["status"])
            self.live.update(t)
        elif p["t"] - self.last >= 30.0:
            self.last = p["t"]
            states = "; ".join(f"{a['agv']}: {a['status']}" for a in p["agvs"].values())
            click.echo(f"{self.headline(p)} | {states}", err=True)

    def close(self) -> None:
        if self.live is not None:
            self.live.stop()


def _duration(s: float) -> str:
    return f"{s:.0f} s" if s < 90 else f"{s / 60:.0f} min"


@click.command("run")
@click.argument("recipe", required=False, type=click.Path(dir_okay=False))
@click.option("--plant", type=click.Path(dir_okay=False), default=None,
              help=PLANT_HELP)
@click.option("--strategy", type=click.Choice(["event", "classic"]), default="event", show_default=True,
              help="event: follow the dependency graph and station events; classic: the 2015 way.")
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed of the simulated plant.")
@click.option("--faults", default=None, metavar="SPEC",
              help="e.g. radio-loss=0.05,latency=100ms,jitter=50ms,camera-drop=0.02 (also kill-link=AGV@T, "
                   "station-fail=DEV, station-stuck=DEV).")
@click.option("--report", "report_dir", type=click.Path(file_okay=False), default=None,
              help="Write the HTML/PNG report (and the journal) into this directory.")
@click.option("--resume", type=click.Path(dir_okay=False), default=None,
              help="Continue the run recorded in this journal (after Ctrl-C, a crash or a power cut).")
@click.option("--journal", "journal_path", type=click.Path(dir_okay=False), default=None,
              help="Journal file (default: REPORT/journal.jsonl or build/runs/RECIPE-TIME.jsonl; its format: "
                   "the docstring of pipeless/execute/journal.py).")
@click.option("--force", is_flag=True,
              help="Overwrite the journal (--journal, or --report's journal.jsonl) even when it holds "
                   "an unfinished run.")
@click.option("--overrun-ms", type=click.FloatRange(min=1.0), default=100.0, show_default=True,
              help="Hardware runs: when one control-loop tick takes longer than this, every AGV is "
                   "sent STOP and the run ends naming the device that took the time.")
@click.option("--firmware", type=click.Choice(["sil", "avr"]), default="sil", show_default=True,
              help="Firmware in the loop: the portable core (sil) or the AVR image under simavr (avr).")
@click.option("--time-limit", type=TIME_LIMIT, default=10.0, show_default=True, help=TIME_LIMIT_HELP)
@click.option("--agvs", default=None, help=AGVS_HELP)
@click.option("--realtime", is_flag=True,
              help="Pace the simulated plant to the wall clock (default: as fast as it can).")
@click.option("--dashboard", "dashboard", default=None, metavar="[HOST:]PORT",
              help="Serve the live dashboard here (default host 127.0.0.1; port 0: any free port). "
                   "Its controls need the token printed at start.")
@click.option("--plan", "plan_path", type=click.Path(dir_okay=False), default=None,
              help="Execute this plan (written by `pipeless plan RECIPE --out FILE`) instead of planning; "
                   "it must have been made for this recipe and plant file as they are now.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.option("--quiet", is_flag=True, help="No progress display.")
@clock_option
def run_cmd(recipe, plant, strategy, seed, faults, report_dir, resume, journal_path, force, overrun_ms,
            firmware, time_limit, agvs, realtime, dashboard, plan_path, as_json, quiet, clock_file) -> None:
    """Run RECIPE on the plant: plan, then execute it event by event with every AGV's
    firmware, the camera and the stations in the loop. Without --plant the default
    simulated plant is used.

    After a fresh run it prints the physical limit (limit_s: the shortest makespan the
    recipe could have with every transit at the fastest physically possible drive;
    limit_ratio = makespan / limit_s) and the critical path's time budget; --json gives
    them with the budget of every AGV (time_budget), the report draws it."""
    from ..execute.faults import parse_faults
    from ..execute.run import run_recipe
    from ..execute.run_control import RunControl

    if recipe is None and resume is None:
        bad_input("give a RECIPE, or --resume JOURNAL")
    parse_faults(faults)  # a bad --faults is reported before anything else is loaded
    output_dir(report_dir, "--report")
    output_file(journal_path, "--journal")
    loaded_plant = None
    if recipe is not None:
        from .plan import load_inputs
        _, loaded_plant = load_inputs(recipe, plant)  # bad files are reported here, with a note on storage room
    use_agvs = parse_agvs(agvs, loaded_plant)
    if clock_file is not None:
        apply_clock(clock_file, scaled_devices(plant))
    dash = _open_dashboard(dashboard, realtime) if dashboard is not None else None
    control = dash.control if dash else RunControl()
    channel = _open_stop_channel(plant, resume, control)
    progress = _Progress(quiet or as_json)
    res = None
    try:
        res = run_recipe(recipe, plant, strategy=strategy, seed=seed, faults=faults if faults else None,
                         report_dir=report_dir, resume=resume, firmware=firmware,
                         journal_path=journal_path, time_limit_s=time_limit, on_progress=progress,
                         use_agvs=use_agvs, realtime=realtime, control=control,
                         observers=[dash.observer] if dash else (), force=force,
                         overrun_s=overrun_ms / 1000.0, plan_path=plan_path)
    finally:
        progress.close()
        if dash is not None:
            dash.close()
        if channel is not None:
            channel.finish(res.status if res else "failed", res.message if res else "the run ended in its set-up",
                           str(res.journal) if res and res.journal else None)
    if res.report and res.journal:
        from ..dashboard import add_replay_to_report
        add_replay_to_report(res.report, res.journal)
    if as_json:
        emit_json(res.summary())
    else:
        click.echo(res.text())
    if res.status == "interrupted":
        sys.exit(EXIT_INTERRUPTED)
    if not res.completed:
        sys.exit(EXIT_FAILED)
    if res.collisions:
        # Every layer may be done, but AGVs touched: that is a failed run, not a success.
        click.echo(f"run failed its safety bar: {res.collisions} collision(s) between AGVs", err=True)
        sys.exit(EXIT_FAILED)


def scaled_devices(plant_path: str | None) -> list[tuple[str, str]]:
    """Every device of the plant file as (its plant-file line, URI), for --clock: the
    AGV links, the camera's source and a PLC's address (a simulated one has none)."""
    from ..model.plant import load_plant, plant_line

    if plant_path is None:
        bad_input("--clock: give --plant, the hardware plant file the simulated world serves")
    p = load_plant(plant_path)
    out = [(plant_line(p, ("agvs", i, "uri")), a.uri) for i, a in enumerate(p.agvs)]
    if isinstance(p.camera, dict):
        out.append((plant_line(p, ("camera", "source")), str(p.camera.get("source"))))
    elif p.camera != "sim":
        out.append((plant_line(p, ("camera",)), "camera index 0"))
    drv = p.stations_driver
    if not (drv in (None, "sim") or (isinstance(drv, dict) and drv.get("type") == "sim")):
        host = drv.get("host", "127.0.0.1") if isinstance(drv, dict) else "?"
        port = drv.get("port", 8000) if isinstance(drv, dict) else "?"
        out.append((plant_line(p, ("stations_driver",)), f"tcp://{host}:{port}"))
    return out


def _open_stop_channel(plant: str | None, resume: str | None, control):
    """Listen for `pipeless stop --plant PLANT` (execute/stop_channel.py) on the plant this
    run uses: --plant, else the one its resumed journal names, else the default plant."""
    from ..execute.journal import JournalError, load_resume_state
    from ..execute.stop_channel import StopChannel, StopChannelError
    from ..model.resources import default_plant

    if plant is None and resume is not None:
        try:
            plant = load_resume_state(resume).run.plant
        except (JournalError, OSError):
            return None   # run_recipe reports the journal's problem with its line
    try:
        return StopChannel.open(plant or default_plant(), control)
    except StopChannelError as exc:
        # The run still stops on Ctrl-C, SIGTERM and the robots' watchdogs; say what is missing.
        click.echo(f"warning: {exc}; `pipeless stop` cannot reach this run", err=True)
        return None


def _open_dashboard(value: str, realtime: bool):
    from ..dashboard import BindError, LiveDashboard, parse_bind

    try:
        host, port = parse_bind(value, "--dashboard")
        dash = LiveDashboard.open(host, port, realtime=realtime)
    except BindError as exc:
        bad_input(str(exc))
    click.echo(f"dashboard: {dash.url} (read-only); with controls: {dash.control_url}", err=True)
    click.echo(f"dashboard token: {dash.token}", err=True)
    return dash


COMMANDS = [run_cmd]
