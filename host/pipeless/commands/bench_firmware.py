"""`pipeless bench firmware`: timing, stack and UART figures of the real Mega image
running under simavr (build/libpipeless_avrsim.so) on a one-AGV simulated plant."""

from __future__ import annotations

import click

from .bench import bench
from .common import PLANT_HELP, Progress, bad_input, emit_json

KEYS = ("poll_ms_mean", "poll_jitter_ms", "cmd_latency_ms_p99", "loop_ms_max",
        "stack_free_bytes", "uart_drops")
SIGN_KEYS = ("sign_cycles_mean", "sign_cycles_max", "sign_calls")
TARGETS = {
    "sign_cycles_mean": "",
    "sign_cycles_max": "",
    "sign_calls": "",
    "poll_ms_mean": "200 ± 1",
    "poll_jitter_ms": "≤ 1",
    "cmd_latency_ms_p99": "≤ 5",
    "loop_ms_max": "",
    "stack_free_bytes": "≥ 1024",
    "uart_drops": "0",
}


@bench.command("firmware")
@click.option("--seconds", default=20.0, show_default=True, type=click.FloatRange(1.0, 600.0),
              help="Simulated seconds of DRIVE commands (100-198 ms apart) to measure over.")
@click.option("--seed", default=0, show_default=True, type=int, help="Simulator seed.")
@click.option("--plant", "plant_path", default=None, type=click.Path(dir_okay=False),
              help=PLANT_HELP + " Its first AGV is used.")
@click.option("--keyed", is_flag=True, help="The robot has a signing key and every frame is "
              "signed: adds the cycles per signature (pl_sign_mac) to the figures.")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
@click.option("--all", "show_all", is_flag=True, help="With --json: include context figures.")
def bench_firmware_cmd(seconds: float, seed: int, plant_path: str | None, keyed: bool,
                       as_json: bool, show_all: bool) -> None:
    """Emulate the flashed image (simavr, 16 MHz) and measure: OI poll period and
    jitter (UART1 byte timestamps), latency from a host frame's last byte to the drive
    command it causes, worst-case main-loop time, untouched stack (painted at boot),
    and bytes lost on either UART at 57600 baud with telemetry at 5 Hz."""
    from ..model.plant import PlantError, load_plant
    from ..sim import FirmwareError
    from ..sim.avr import AvrSimError, bench_firmware

    try:
        plant = load_plant(plant_path) if plant_path else load_plant()
    except (PlantError, OSError) as exc:
        bad_input(f"plant file {plant_path}: {exc}")
    if as_json:
        progress = None
        bar_ctx = None
    else:
        bar_ctx = Progress(int(seconds * 10), "emulating (0.1 s steps)")
        bar = bar_ctx.__enter__()

        def progress(done_s: float, total_s: float) -> None:
            bar.update(int(done_s * 10) - bar.done)
    try:
        result = bench_firmware(seconds=seconds, seed=seed, plant=plant, progress=progress,
                                keyed=keyed)
    except (AvrSimError, FirmwareError) as exc:
        bad_input(str(exc))
    finally:
        if bar_ctx is not None:
            bar_ctx.__exit__(None, None, None)
    d = result.as_dict()
    keys = KEYS + (SIGN_KEYS if keyed else ())
    if as_json:
        emit_json(d if show_all else {k: d[k] for k in keys})
        return
    for k in keys:
        click.echo(f"{k:20s} {d[k]!s:>10}   target {TARGETS[k]}")
    click.echo(f"(polls {d['polls']}, commands {d['commands']}, telemetry {d['telemetry_hz']} Hz, "
               f"stack free by SP {d['stack_free_sp']} B, bad frames {d['bad_frames']}, "
               f"OI errors {d['oi_errors']})")
    click.echo(f"{d['sim_seconds']} simulated s in {d['wall_seconds']} s wall "
               f"({d['wall_per_sim_second']} s wall, {d['cpu_per_sim_second']} s CPU per emulated second)")
