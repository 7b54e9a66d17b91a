"""`pipeless sim …`: the simulated plant as a service for other programs."""

from __future__ import annotations

import signal
import sys

import click

from .common import (DEFAULT_PLANT_WORDS, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_UNREACHABLE, bad_input,
                     emit_json, fail, output_file)


@click.group("sim")
def sim() -> None:
    """Serve simulated AGVs to other programs."""


@sim.command("serve")
@click.option("--pty", "use_pty", is_flag=True,
              help="Serve ONE AGV on a new pseudo-terminal (prints its path). Without --pty, "
                   "serve the whole hardware plant file given by --plant.")
@click.option("--agv", default="agv1", show_default=True, help="AGV name in the plant file (--pty).")
@click.option("--seed", type=int, default=0, show_default=True,
              help="Random seed of the simulated plant (its robots, sensors and radio).")
@click.option("--firmware", type=click.Choice(["sil", "avr"]), default="sil", show_default=True,
              help="The portable core (sil) or the real AVR image under simavr (avr).")
@click.option("--plant", type=click.Path(dir_okay=False), default=None,
              help="Plant file. With --pty: the plant to simulate (default: "
                   + DEFAULT_PLANT_WORDS + "). Without: a HARDWARE plant file whose AGV "
                   "links, PLC and camera are served where it says.")
@click.option("--motor-speed", type=click.FloatRange(min=0, min_open=True), default=200.0,
              show_default=True, help="Simulated PLC motor speed, position units per second.")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Stop after this many seconds (default: until Ctrl-C or SIGTERM).")
@click.option("--truth", "truth_path", type=click.Path(dir_okay=False), default=None,
              help="With --plant: write the simulator's ground-truth poses (JSON lines, wall "
                   "clock) to this file, e.g. to measure a run's real hand-over errors.")
@click.option("--truth-period", type=click.FloatRange(min=0.002, max=10.0), default=0.1, show_default=True,
              help="Seconds between two ground-truth records.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary when done.")
@click.option("--time-scale", type=click.FloatRange(1.0, 20.0), default=1.0, show_default=True,
              metavar="K", help="With --plant and --clock: run the world up to K times faster "
                                "than the wall clock (slower while this machine cannot keep up).")
@click.option("--clock", "clock_file", type=click.Path(dir_okay=False), default=None, metavar="FILE",
              help="Publish the world's time in FILE (created): its clients take plant time "
                   "from it (their --clock FILE).")
def serve(use_pty: bool, agv: str, seed: int, firmware: str, plant: str | None,
          motor_speed: float, duration: float | None, truth_path: str | None, truth_period: float,
          as_json: bool, time_scale: float, clock_file: str | None) -> None:
    """Run simulated hardware in REAL time for other programs to talk to.

    \b
    --pty: one simulated AGV (firmware + Create) on a pseudo-terminal; prints the device
    path on the first line of stdout; then e.g. `pipeless agv info serial:///dev/pts/N`,
    exactly as with a robot on a USB adapter.
    \b
    --plant HW.yaml (no --pty): the whole plant of a hardware plant file — every AGV behind
    its link URI (serial://socket://HOST:PORT, serial:///path as a pty symlink,
    udp://HOST:PORT), the PLC simulator on stations_driver's host/port and framing, and the
    ceiling camera as an MJPEG-over-HTTP stream at camera.source rendered through
    camera.calibration. Prints one line "ready" on stdout once everything listens; then
    `pipeless run RECIPE --plant HW.yaml` drives it like the real plant.
    \b
    --time-scale K --clock FILE: the world runs up to K times faster than the wall clock
    (--duration and the truth's times are plant time), lowering its rate while it or its
    camera falls behind; its clients read its time from FILE (their --clock FILE).
    """
    output_file(truth_path, "--truth")
    output_file(clock_file, "--clock")
    if (time_scale != 1.0 or clock_file is not None) and (use_pty or clock_file is None or plant is None):
        bad_input("--time-scale K needs --plant and --clock FILE (and --clock needs --plant): a "
                  "time-scaled world publishes its time for its clients")
    # SIGTERM (a service manager's stop) ends serving cleanly, exit 0; Ctrl-C ends it the same
    # way but exits 130, as every command does when interrupted.
    stopping = {"flag": False, "interrupted": False}

    def _stop(signum, _frame):
        stopping["flag"] = True
        stopping["interrupted"] |= signum == signal.SIGINT

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    _serve(use_pty, agv, plant, seed, firmware, motor_speed, duration, truth_path, truth_period,
           as_json, lambda: stopping["flag"], time_scale, clock_file)
    if stopping["interrupted"]:
        click.echo("interrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)


def _serve(use_pty, agv, plant, seed, firmware, motor_speed, duration, truth_path, truth_period,
           as_json, should_stop, time_scale: float = 1.0, clock_file: str | None = None) -> None:
    from ..link import LinkError, UriError
    from ..model.plant import PlantError

    if not use_pty:
        _serve_plant(plant, seed, firmware, motor_speed, duration, truth_path, truth_period, as_json,
                     should_stop, time_scale, clock_file)
        return
    from ..session import serve_sim_pty

    def ready(path: str) -> None:
        click.echo(path)
        click.echo(f"serving simulated {agv} (firmware {firmware}, seed {seed}) on {path}; "
                   f"connect with: pipeless agv info serial://{path}", err=True)
        sys.stdout.flush()

    try:
        summary = serve_sim_pty(agv, plant=plant, seed=seed, firmware=firmware,
                                duration=duration, on_ready=ready, should_stop=should_stop)
    except (LinkError, PlantError, ValueError, OSError) as exc:
        unreachable = isinstance(exc, (LinkError, OSError)) and not isinstance(exc, UriError)
        fail(str(exc), EXIT_UNREACHABLE if unreachable else EXIT_BAD_INPUT)
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"served {summary['served_s']:.1f} s: {summary['bytes_to_agv']} bytes in, "
                   f"{summary['bytes_from_agv']} out", err=True)


def _serve_plant(plant, seed, firmware, motor_speed, duration, truth_path, truth_period, as_json, should_stop,
                 time_scale: float = 1.0, clock_file: str | None = None) -> None:
    from ..link import LinkError
    from ..model.plant import PlantError
    from ..session.serve_plant import ServeError, serve_plant

    if plant is None:
        fail("sim serve: give --pty (one AGV) or --plant HW.yaml (a hardware plant file to serve)", EXIT_BAD_INPUT)

    def ready(where: dict) -> None:
        for what, at in where.items():
            click.echo(f"serving {what}: {at}", err=True)
        click.echo("ready")
        sys.stdout.flush()

    try:
        summary = serve_plant(plant, seed=seed, firmware=firmware, duration=duration,
                              motor_speed=motor_speed, on_ready=ready, should_stop=should_stop,
                              truth_path=truth_path, truth_period_s=truth_period,
                              time_scale=time_scale, clock_path=clock_file)
    except PlantError as exc:
        fail(str(exc), EXIT_BAD_INPUT)
    except ServeError as exc:
        fail(str(exc), exc.exit_code)
    except (LinkError, OSError, ValueError) as exc:
        fail(str(exc), EXIT_UNREACHABLE)
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"served {summary['served_s']:.1f} s", err=True)


COMMANDS = [sim]
