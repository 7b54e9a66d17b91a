"""Helpers shared by every command module: exit codes, JSON output and error exits."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, NoReturn

import click

from ..model.resources import default_plant

# The one exit-code rule of every command (cli.py maps exceptions onto it, `pipeless --help`
# and the README state it).
EXIT_OK = 0
EXIT_FAILED = 1        # the operation ran and failed (a run that stopped, a plan the checker rejects)
EXIT_BAD_INPUT = 2     # bad input or configuration (files, flags, URIs)
EXIT_UNREACHABLE = 3   # a device or link could not be reached
EXIT_INTERRUPTED = 130  # Ctrl-C

EXIT_CODES_HELP = ("Exit codes (every command): 0 success · 1 ran and failed (a run that stopped, a plan "
                   "the checker rejects) · 2 bad input or configuration · 3 a device or link could not "
                   "be reached · 130 interrupted · 141 the reader of the output went away "
                   "(`pipeless … | head`).")


class CommandFailed(click.ClickException):
    """One located message on stderr and the exit code of the rule above."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code

    def show(self, file=None) -> None:
        click.echo(f"error: {self.format_message()}", err=True)


def emit_json(obj: Any) -> None:
    """Print one JSON document on stdout (for --json). A figure without a value (the
    separation of a single AGV is infinite) is null: Python would write Infinity or NaN,
    which no JSON parser but Python's takes."""
    click.echo(json.dumps(_finite(obj), indent=2, sort_keys=False, default=_default, allow_nan=False))


def separation_mm(v: float) -> str:
    """A separation for people, or "—" where there is none (a single AGV: infinite)."""
    return f"{v:.0f} mm" if math.isfinite(v) else "—"


def _finite(o: Any) -> Any:
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if hasattr(o, "tolist"):  # numpy scalars and arrays
        return _finite(o.tolist())
    return o


def _default(o: Any) -> Any:
    # Paths and other objects in results: their text.
    return str(o)


def fail(message: str, code: int) -> NoReturn:
    """Stop the command with one clear message and an exit code of the rule (EXIT_*)."""
    raise CommandFailed(message, code)


def bad_input(message: str) -> NoReturn:
    """Stop the command: the user's input or configuration is wrong (exit 2)."""
    raise CommandFailed(message, EXIT_BAD_INPUT)


# The one rule for what a command writes where the user says (--out, --html, --journal,
# --truth, --report …): a file goes into a directory that exists, and a directory the command
# fills is created only inside one that exists — a mistyped path is told, never created.
# Places pipeless chooses itself (build/runs/, calibration/) are created as needed.
def output_file(path: str | None, flag: str) -> Path | None:
    """The file `flag` names, checked by the rule above before any work (None passes)."""
    if path is None:
        return None
    p = Path(path)
    parent = p.absolute().parent
    if not parent.is_dir():
        bad_input(f"{flag} {path}: the directory {parent} does not exist")
    if p.is_dir():
        bad_input(f"{flag} {path}: is a directory, expected a file name")
    return p


def output_dir(path: str | None, flag: str) -> Path | None:
    """The directory `flag` names for the command to fill (created later if missing)."""
    if path is None:
        return None
    p = Path(path)
    if p.exists() and not p.is_dir():
        bad_input(f"{flag} {path}: exists and is not a directory")
    parent = p.absolute().parent
    if not p.exists() and not parent.is_dir():
        bad_input(f"{flag} {path}: the directory {parent} does not exist")
    return p


TIME_LIMIT = click.FloatRange(min=0, min_open=True)
# CP-SAT runs on its deterministic clock so that the same recipe and plant give the same
# plan on every machine; how much wall time one of its seconds takes depends on the CPU.
TIME_LIMIT_HELP = ("Scheduler budget in CP-SAT deterministic seconds (reproducible plans). Wall time "
                   "depends on the CPU and adds the warm start; the solver stops at 4x + 5 s of wall "
                   "time at the latest.")
# schedule and plan, where the user waits for the result: a limit the user gives bounds the
# wall time. Without one the default is the deterministic budget `run` plans with, so that the
# plan shown is the plan run executes (CP-SAT's deterministic second costs several of wall time
# on a small machine: a wall bound of the same figure would end the search far earlier).
DEFAULT_SCHEDULE_BUDGET_S = 10.0
WALL_TIME_LIMIT_HELP = (f"Seconds of wall time the scheduling may take, warm start and every solver round "
                        f"included; CP-SAT searches up to as many of its deterministic seconds within "
                        f"them, and the output says when the wall time ended the search first. Default: "
                        f"{DEFAULT_SCHEDULE_BUDGET_S:g} deterministic seconds, as `pipeless run` plans (the "
                        f"same plan on every machine; at most 4x + 5 s of wall time per solver round).")


# The default plant is package data: say where it is installed, so that a user outside the
# source tree can copy it as the start of their own.
DEFAULT_PLANT_WORDS = f"the plant shipped with pipeless, {default_plant()}"
PLANT_HELP = f"Plant file (default: {DEFAULT_PLANT_WORDS})."


AGVS_HELP = ("How many AGVs get work (a number) or which (agv1,agv2). Default: every non-spare one. "
             "The others are in the plan too: each drives to its park pose at the start, or stands "
             "(a spare on its charger, a robot with movable: false) and every route goes around it.")


def parse_agvs(value: str | None, plant=None):
    """--agvs: None, a count, or a comma-separated list of AGV names; with `plant`, checked
    against its AGVs (a bad value is bad input, found before any planning)."""
    movable = [a.name for a in plant.agvs if a.movable] if plant is not None else None
    if movable == []:
        bad_input(f"{plant.source or plant.name}: no AGV of plant {plant.name!r} may be moved "
                  "(every AGV has movable: false), so none can be given work")
    if value is None:
        return None
    if value.strip().isdigit():
        n = int(value)
        if movable is not None and not 1 <= n <= len(movable):
            of = "" if len(movable) == len(plant.agvs) else f", {len(movable)} of them may be moved"
            bad_input(f"--agvs {value}: give 1 to {len(movable)} (plant {plant.name!r} has {len(plant.agvs)} AGVs{of})")
        return n
    names = list(dict.fromkeys(v.strip() for v in value.split(",") if v.strip()))
    known = [a.name for a in plant.agvs] if plant is not None else None
    if not names or (known is not None and any(n not in known for n in names)):
        bad_input(f"--agvs {value}: expected a number or names of AGVs"
                  + (f" of plant {plant.name!r} ({', '.join(known)})" if known is not None else ""))
    fixed = [n for n in names if movable is not None and n not in movable]
    if fixed:
        bad_input(f"--agvs {value}: AGV {fixed[0]!r} may not be moved (movable: false in plant {plant.name!r})")
    return names


class Progress:
    """Progress of a long command on stderr: click's bar on a terminal; elsewhere (a log, CI,
    a pipe), where a bar prints only its label, one plain line per tenth of the work."""

    def __init__(self, total: int, label: str) -> None:
        self.total, self.label, self.done = max(1, int(total)), label, 0
        stream = click.get_text_stream("stderr")
        self._bar = click.progressbar(length=self.total, label=label, file=stream,
                                      item_show_func=lambda s: s) if stream.isatty() else None
        self._shown = -1

    def __enter__(self) -> "Progress":
        if self._bar is not None:
            self._bar.__enter__()
        else:
            click.echo(f"{self.label}: 0 of {self.total} …", err=True)
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def update(self, n: int = 1, item: str | None = None) -> None:
        self.done = min(self.total, self.done + n)
        if self._bar is not None:
            self._bar.update(n, item)
            return
        tenth = 10 * self.done // self.total
        if tenth > self._shown and tenth > 0:
            self._shown = tenth
            click.echo(f"{self.label}: {self.done} of {self.total}" + (f" ({item})" if item else ""), err=True)


CLOCK_HELP = ("Take plant time from the clock FILE of a time-scaled simulated world "
              "(`pipeless sim serve --time-scale K --clock FILE`), which runs up to K times "
              "faster than the wall clock; start every process of the run with the same FILE. "
              "For loopback tests only: refused for any device not simulated or not on this "
              "machine's loopback (a real AGV, camera, PLC or broker runs on the real clock).")


def clock_option(fn):
    return click.option("--clock", "clock_file", type=click.Path(dir_okay=False), default=None,
                        metavar="FILE", help=CLOCK_HELP)(fn)


def apply_clock(path: str | None, devices) -> None:
    """Take this process's time from the world's clock file at `path` (nothing when None);
    bad input (naming where it is configured) for any of `devices` — (where, URI) pairs —
    that is neither simulated nor on loopback, or for a file that is not a clock."""
    from ..model.clock import use_clock_file
    from ..model.host_address import uri_on_loopback
    from ..model.plant_clock import ClockFileError

    if path is None:
        return
    for where, uri in devices:
        if not uri_on_loopback(str(uri)):
            bad_input(f"{where}: --clock {path} runs only against a simulated world on this "
                      f"machine; {uri} may be a real device, which runs on the real clock")
    try:
        use_clock_file(path)
    except ClockFileError as exc:
        bad_input(f"--clock: {exc}")
