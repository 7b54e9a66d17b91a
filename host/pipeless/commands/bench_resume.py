"""`pipeless bench resume`: interrupt a run with SIGINT at many plant times and resume it."""

from __future__ import annotations

import tempfile
from pathlib import Path

import click

from .bench import bench
from .common import TIME_LIMIT, bad_input, emit_json, output_dir


def _times(text: str) -> list[float]:
    try:
        out = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        bad_input(f"--times must be plant seconds separated by commas, got {text!r}")
    if not out or any(t <= 0 for t in out) or out != sorted(out):
        bad_input(f"--times must be increasing positive plant seconds, got {text!r}")
    return out


@bench.command("resume")
@click.argument("recipe", type=click.Path(dir_okay=False))
@click.option("--times", default="60,150,240,330,420,510,600,690,780,870,960,1050", show_default=True,
              help="Plant seconds at which to interrupt (SIGINT, as Ctrl-C would).")
@click.option("--independent", is_flag=True,
              help="A fresh run for every time, interrupted there and resumed (default: one run "
                   "interrupted at every time in turn, the times counted across its resumes).")
@click.option("--time-limit", type=TIME_LIMIT, default=2.0, show_default=True, help="Scheduler budget of each plan "
              "(CP-SAT deterministic seconds).")
@click.option("--workdir", type=click.Path(file_okay=False), default=None, help="Keep the journals here.")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
def bench_resume(recipe, times, independent, time_limit, workdir, as_json):
    """Interrupt RECIPE (such as examples/recipes/demo.yaml) at each time, resume, and
    check that the run completes with every layer done exactly once and no collision.
    Exits 1 otherwise."""
    from ..execute import resume_sweep

    ts = _times(times)
    output_dir(workdir, "--workdir")
    wd = Path(workdir) if workdir else Path(tempfile.mkdtemp(prefix="pipeless-resume-"))
    wd.mkdir(parents=True, exist_ok=True)

    def show(row: dict) -> None:
        if not as_json:
            click.echo(f"  {row.get('interrupt_at')}: {row.get('status', '')}{' ok' if row.get('ok') else ''}", err=True)

    run = resume_sweep.independent if independent else resume_sweep.chain
    out = run(recipe, ts, wd, progress=show, time_limit_s=time_limit)
    out["workdir"] = str(wd)
    if as_json:
        emit_json(out)
    elif independent:
        for r in out["rows"]:
            o = r["outcome"]
            click.echo(f"interrupt at {r['interrupted_at']} s: {o['status']}, layers once {o['layers_once']}/{o['layers']}, "
                       f"collisions {o['collision_events']}{'' if r['ok'] else '  FAILED'}")
    else:
        o = out["outcome"]
        click.echo(f"interrupted at {', '.join(str(t) for t in out['interrupted_at'])} s; final {o['status']}, "
                   f"layers once {o['layers_once']}/{o['layers']}, repeated {o['layers_repeated'] or 'none'}, "
                   f"collisions {o['collision_events']}")
    click.echo("resume sweep: " + ("OK" if out["ok"] else "FAILED"), err=True)
    if not out["ok"]:
        raise SystemExit(1)
