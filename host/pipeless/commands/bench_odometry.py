"""`pipeless bench odometry`: the encoder experiments of the 2015 report (Garza et al.,
Advanced AGV Drive Control in a Pipeless Plant, group project report, TU Dortmund, April
2015), repeated in simulation."""

from __future__ import annotations

import click

from .bench import bench
from .common import EXIT_BAD_INPUT, EXIT_FAILED, Progress, emit_json, fail


def _table(rows: list[dict], unit: str, key: str, label: str) -> list[str]:
    lines = [f"{label:>14s}  {'speed':>6s}  {'sim ' + unit:>10s}  {'sim err':>8s}  "
             f"{'2015 ' + unit:>10s}  {'2015 err':>8s}  {'diff':>6s}  {'bar':>5s}"]
    for r in rows:
        # the bar: the 2015 samples' spread (Tables 1-2) or 1 % of target (Tables 3-4)
        bar = f"  {r['bar']:>5.1f} {'ok' if r['within_bar'] else 'MISS'}" if "bar" in r else ""
        lines.append(
            f"{r.get('method', r.get('shape')):>14s}  {r['speed']:>6d}  {r[key]:>10.1f}  "
            f"{r['error_pct']:>7.2f}%  {r['seed_' + key]:>10.1f}  {r['seed_error_pct']:>7.2f}%  "
            f"{r['error_pct'] - r['seed_error_pct']:>+6.2f}{bar}")
    return lines


@bench.command("odometry")
@click.option("--runs", type=click.IntRange(1, 100), default=10, show_default=True,
              help="Runs per speed and method (the 2015 report used 10 linear, 5 angular).")
@click.option("--seed", type=int, default=0, show_default=True, help="Simulation seed.")
@click.option("--firmware", default="sil", show_default=True,
              help="Firmware target in the loop: sil, avr, or a library path.")
@click.option("--method", "methods", multiple=True, type=click.Choice(["host-stop", "firmware-stop"]),
              help="Only these methods (default both).")
@click.option("--no-profiles", is_flag=True, help="Skip the 10 s profile runs (Tables 3-4).")
@click.option("--no-calibration", is_flag=True,
              help="Run firmware-stop with factory odometry parameters instead of calibrating "
                   "ODOM_SCALE_PPM, ODOM_REVERSE_PPM, ODOM_SLIP_PPM (three measured straight "
                   "drives) and WHEELBASE_UM (one measured 360 degree turn) first, as a lab would.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def odometry(runs: int, seed: int, firmware: str, methods: tuple[str, ...], no_profiles: bool,
             no_calibration: bool, as_json: bool) -> None:
    """Repeat the 2015 encoder experiments in the simulator (real firmware in the loop).

    500 mm moves at +-50..200 mm/s and 360 degree clockwise turns at 50..200 mm/s, each
    stopped by the host from TELEMETRY (host-stop, the 2015 method) and by the firmware's
    closed-loop MOVE/TURN (firmware-stop); then 10 s open-loop moves with ramp and
    rectangular profiles. Prints the mean really travelled (simulated ground truth) and
    the error beside Tables 1-4 of the 2015 report (Garza et al., Advanced AGV Drive
    Control in a Pipeless Plant, group project report, TU Dortmund, April 2015), with
    each row's bar: the 2015 samples' standard deviation (Tables 1-2) or 1 % of target
    (Tables 3-4). The robot physics and the 2015 measurement chain it prints are fitted
    jointly to all four tables (python -m pipeless.sim.odometry_fit re-runs the fit).
    """
    from ..sim import FirmwareError
    from ..sim.odometry_bench import METHODS, BenchConfig, BenchError, run_odometry_bench, total_runs

    cfg = BenchConfig(runs=runs, seed=seed, firmware=firmware)
    methods = tuple(methods) or METHODS
    n = total_runs(cfg, methods, not no_profiles, not no_calibration)
    try:
        with Progress(n, "odometry runs") as bar:
            result = run_odometry_bench(cfg, methods, not no_profiles,
                                        progress=lambda label: bar.update(1, label),
                                        calibrate=not no_calibration)
    except FirmwareError as exc:
        fail(str(exc), EXIT_BAD_INPUT)
    except BenchError as exc:
        fail(str(exc), EXIT_FAILED)
    if as_json:
        emit_json(result)
        return
    click.echo("robot physics: " + ", ".join(f"{k} {v:g}" for k, v in result["physics"].items()))
    click.echo("2015 chain (host-stop): " + ", ".join(f"{k} {v:g}" for k, v in result["chain_2015"].items()))
    if "firmware-stop" in methods:
        cal = result.get("firmware_stop_calibration")
        click.echo("firmware-stop robot: " + (
            "calibrated against ground truth: " + ", ".join(f"{k} {v}" for k, v in cal.items())
            if cal and not no_calibration else "factory odometry parameters"))
    click.echo("Linear: 500 mm moves (mm really travelled, mean of %d runs)" % runs)
    for line in _table(result["linear"], "mm", "mean_mm", "method"):
        click.echo(line)
    click.echo("\nAngular: 360 deg clockwise turns (deg really turned)")
    for line in _table(result["angular"], "deg", "mean_deg", "method"):
        click.echo(line)
    if result["profile"]:
        click.echo("\nProfiles: 10 s open-loop DRIVE every 100 ms (target = speed x 10 s)")
        for line in _table(result["profile"], "mm", "mean_mm", "shape"):
            click.echo(line)
