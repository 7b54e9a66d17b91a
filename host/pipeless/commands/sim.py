"""`pipeless sim …`: the simulated plant as a service for other programs."""

from __future__ import annotations

import signal
import sys

import click

from .common import emit_json, fail


@click.group("sim")
def sim() -> None:
    """Serve simulated AGVs to other programs."""


@sim.command("serve")
@click.option("--pty", "use_pty", is_flag=True, required=True,
              help="Expose the AGV on a pseudo-terminal (the only mode so far).")
@click.option("--agv", default="agv1", show_default=True, help="AGV name in the plant file.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--firmware", type=click.Choice(["sil", "avr"]), default="sil", show_default=True,
              help="The portable core (sil) or the real AVR image under simavr (avr).")
@click.option("--plant", type=click.Path(dir_okay=False), default=None,
              help="Plant file (default examples/plants/default.yaml).")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Stop after this many seconds (default: until Ctrl-C or SIGTERM).")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary when done.")
def serve(use_pty: bool, agv: str, seed: int, firmware: str, plant: str | None,
          duration: float | None, as_json: bool) -> None:
    """Run one simulated AGV (firmware + Create) in REAL time on a pseudo-terminal.

    Prints the device path on the first line of stdout; then, e.g.:
    pipeless agv info serial:///dev/pts/N  — exactly as with a robot on a USB adapter.
    """
    from ..link import LinkError
    from ..planning.plant import PlantError
    from ..session import serve_sim_pty

    stopping = {"flag": False}

    def _stop(*_):
        stopping["flag"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)

    def ready(path: str) -> None:
        click.echo(path)
        click.echo(f"serving simulated {agv} (firmware {firmware}, seed {seed}) on {path}; "
                   f"connect with: pipeless agv info serial://{path}", err=True)
        sys.stdout.flush()

    try:
        summary = serve_sim_pty(agv, plant=plant, seed=seed, firmware=firmware,
                                duration=duration, on_ready=ready,
                                should_stop=lambda: stopping["flag"])
    except (LinkError, PlantError, ValueError, OSError) as exc:
        fail(str(exc), 3 if isinstance(exc, (LinkError, OSError)) else 2)
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"served {summary['served_s']:.1f} s: {summary['bytes_to_agv']} bytes in, "
                   f"{summary['bytes_from_agv']} out", err=True)


COMMANDS = [sim]
