"""`pipeless vda5050 …`: pipeless AGVs as VDA 5050 2.1 vehicles over MQTT.

Errors map onto the exit-code rule in cli.py (VdaError bad input, BrokerUnreachable and
LinkError unreachable); a vehicle stopped by SIGTERM or --duration exits 0.
"""

from __future__ import annotations

import signal
from typing import Any

import click

from .common import DEFAULT_PLANT_WORDS, EXIT_FAILED, apply_clock, clock_option, emit_json, fail


@click.group("vda5050")
def vda5050() -> None:
    """Speak VDA 5050 2.1 (JSON over MQTT) with any master control."""


@vda5050.command("vehicle")
@click.argument("agv_uri")
@click.option("--broker", required=True, metavar="mqtt://HOST:PORT", help="The MQTT broker.")
@click.option("--serial", "serial", required=True, metavar="SN",
              help="The vehicle's serialNumber (topic uagv/v2/MANUFACTURER/SN/...).")
@click.option("--manufacturer", default="pipeless", show_default=True,
              help="The vehicle's manufacturer topic level.")
@click.option("--plant", type=click.Path(dir_okay=False), default=None,
              help="Plant file: limits, map name and, for sim://, the robot's start "
                   "(default: " + DEFAULT_PLANT_WORDS + ").")
@click.option("--seed", type=int, default=0, show_default=True, help="sim:// only: random seed of the simulated plant.")
@click.option("--firmware", type=click.Choice(["sil", "avr"]), default="sil",
              show_default=True, help="sim:// only: firmware target.")
@click.option("--camera", type=click.Choice(["sim", "none"]), default="sim", show_default=True,
              help="sim:// only: the simulated plant camera corrects the odometry before "
                   "every leg step (none: odometry only).")
@click.option("--poses", default=None, metavar="mqtt://HOST:PORT",
              help="Take camera fixes from a vision process (pipeless locate --publish) on "
                   "this broker instead; the AGV holds while they are stale.")
@click.option("--camera-name", default="ceiling", show_default=True,
              help="With --poses: the publishing camera's name.")
@click.option("--robot-id", type=click.IntRange(1, 255), default=None,
              help="With --poses: the robot's marker id (default: the plant file's).")
@click.option("--state-period", type=click.FloatRange(0.05, 30.0), default=1.0,
              show_default=True, help="Seconds between state messages when nothing changes.")
@click.option("--duration", type=click.FloatRange(min=0.0), default=None,
              help="Stop after this many seconds (default: until SIGTERM or Ctrl-C).")
@click.option("--json", "as_json", is_flag=True, help="Print the run summary as JSON.")
@clock_option
def vehicle(agv_uri: str, broker: str, serial: str, manufacturer: str, plant: str | None,
            seed: int, firmware: str, camera: str, poses: str | None, camera_name: str,
            robot_id: int | None, state_period: float, duration: float | None,
            as_json: bool, clock_file: str | None) -> None:
    """Expose the AGV at AGV_URI (sim://NAME, serial://…, udp://…) as a VDA 5050 vehicle.

    Orders become moves and firmware docking; actions finePositioning, pick, drop,
    waitForTrigger, startCharging, stopCharging, initPosition; instant actions
    cancelOrder, startPause, stopPause, stateRequest, factsheetRequest. State every
    --state-period seconds and on every change; connection ONLINE/OFFLINE, retained, with
    the last will CONNECTIONBROKEN. Times (--state-period, --duration) are plant time.
    """
    from ..vda5050.bridge import run_vehicle

    apply_clock(clock_file, [("AGV_URI", agv_uri), ("--broker", broker)]
                     + ([("--poses", poses)] if poses else []))

    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__("flag", True))

    def ready(info: dict[str, Any]) -> None:
        click.echo(f"vehicle {info['manufacturer']}/{info['serial']} ({info['agv']}) on "
                   f"{info['broker']}", err=True)

    summary = run_vehicle(agv_uri, broker, serial, manufacturer=manufacturer, plant=plant,
                          seed=seed, firmware=firmware, duration=duration,
                          camera=None if camera == "none" or not agv_uri.startswith("sim:")
                          else camera, poses=poses, camera_name=camera_name, robot_id=robot_id,
                          state_period=state_period, should_stop=lambda: stop["flag"],
                          on_ready=ready)
    if as_json:
        emit_json(summary)
    else:
        m = summary["messages"]
        click.echo(f"{summary['serial']}: {summary['elapsed_s']} s, {m['order']} orders, "
                   f"{m['instantActions']} instant actions, {m['state']} states")


@vda5050.command("dock")
@click.argument("serial")
@click.argument("station")
@click.option("--broker", required=True, metavar="mqtt://HOST:PORT", help="The MQTT broker.")
@click.option("--manufacturer", default="pipeless", show_default=True,
              help="The manufacturer topic level of the vehicles the dock talks to.")
@click.option("--plant", type=click.Path(dir_okay=False), default=None,
              help="Plant file with the station (default: " + DEFAULT_PLANT_WORDS + ").")
@click.option("--timeout", type=click.FloatRange(1.0, 3600.0), default=120.0,
              show_default=True, help="Seconds to wait for the dock to finish.")
@click.option("--json", "as_json", is_flag=True, help="Print the outcome as JSON.")
def dock(serial: str, station: str, broker: str, manufacturer: str, plant: str | None,
         timeout: float, as_json: bool) -> None:
    """Send vehicle SERIAL to STATION along the plant's roadmap and dock it (an order whose
    last node carries finePositioning). Exit 0 when it reports FINISHED, 1 otherwise."""
    from ..vda5050.dispatch import dock_vehicle

    out = dock_vehicle(broker, serial, station, manufacturer=manufacturer, plant=plant,
                       timeout=timeout, progress=lambda s: click.echo(s, err=True))
    if as_json:
        emit_json(out)
    else:
        click.echo(f"{serial} at {station}: {out['result']} after {out['duration_s']} s")
    if out["result"] != "FINISHED":
        fail(f"{serial} at {station}: {out['result']}", EXIT_FAILED)


COMMANDS = [vda5050]
