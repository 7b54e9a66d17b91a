"""`pipeless agv …`: talk to one AGV, real or simulated, by transport URI.

Exit codes (the rule of every command): 0 ok · 1 the command was refused, failed or timed
out · 2 bad input (URI, plant, options) or a firmware of another protocol version · 3 the
AGV could not be reached (port, socket, no answer to the handshake).
"""

from __future__ import annotations

import functools
import math
from contextlib import ExitStack
from typing import Any, Callable

import click

from ..agv import AgvClient, Telemetry
from ..session import ops
from ..agv.errors import CommandError, HandshakeError, KeyMismatchError, VersionError
from ..link import LinkError, UriError
from ..model.keyfile import read_key_file
from .common import (EXIT_BAD_INPUT, EXIT_FAILED, EXIT_UNREACHABLE, PLANT_HELP, emit_json, fail,
                     output_file)


def _run_or_exit(label: str, fn: Callable[[], None]) -> None:
    """Run fn; map every expected failure to one clear line and its exit code."""
    from ..session import SessionTimeout

    try:
        fn()
    except (VersionError, UriError, KeyMismatchError) as exc:
        fail(str(exc), EXIT_BAD_INPUT)
    except (HandshakeError, LinkError) as exc:
        fail(str(exc), EXIT_UNREACHABLE)
    except SessionTimeout as exc:
        fail(f"{label}: {exc}", EXIT_FAILED)
    except CommandError as exc:
        fail(str(exc), EXIT_FAILED)
    except (ValueError, KeyError) as exc:   # bad input, incl. PlantError
        fail(str(exc).strip("'\""), EXIT_BAD_INPUT)


def _agv_command(fn: Callable) -> Callable:
    """Shared URI argument, sim:// options and --json of every one-AGV subcommand."""
    @click.argument("uri")
    @click.option("--firmware", type=click.Choice(["sil", "avr"]), default="sil",
                  show_default=True, help="sim:// only: the portable core (sil) or the "
                  "real AVR image under simavr (avr).")
    @click.option("--seed", type=int, default=0, show_default=True,
                  help="sim:// only: random seed of the simulated plant.")
    @click.option("--plant", type=click.Path(dir_okay=False), default=None,
                  help="sim:// only: " + PLANT_HELP)
    @click.option("--key-file", type=click.Path(dir_okay=False), default=None,
                  help="The robot's signing key file (default: the key_file of the --plant "
                  "file's AGV with this URI; none: an unsigned link).")
    @click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
    @functools.wraps(fn)
    def inner(uri: str, firmware: str, seed: int, plant: str | None, key_file: str | None,
              **kw: Any) -> None:
        sim: dict[str, Any] = {"firmware": firmware, "seed": seed, "plant": plant}

        def go() -> None:
            if key_file is not None:
                sim["keys"] = {uri: read_key_file(key_file)}
            fn(uri, sim, **kw)
        _run_or_exit(uri, go)
    return inner


def _n(v: float) -> str:
    """A figure the user typed, as people read it: to 0.1 of its unit, no trailing zeros."""
    return f"{round(v, 1):g}"

@click.group()
def agv() -> None:
    """Talk to one AGV by URI (the same commands on sim://agv1 and on a serial port).

    \b
    URIs:  sim://agv1                         an AGV of the simulated default plant
           serial:///dev/ttyUSB0?baud=57600   the robot's radio/USB serial port
           serial://socket://HOST:PORT        a TCP serial bridge (rfc2217:// too)
           udp://192.168.1.101:3202           an XBee Wi-Fi module
    """


def _print_result(title: str, r: dict[str, Any]) -> None:
    status = "ok" if r.get("ok", True) else r.get("status", "failed")
    line = f"{title}: {status}"
    if r.get("event"):
        line += f", {r['event']}"
        if r.get("detail") is not None:
            line += f" (detail {r['detail']})"
    if r.get("inferred"):
        line += " [end event lost; taken from telemetry]"
    if r.get("duration_s") is not None:
        line += f" in {r['duration_s']:.2f} s"
    click.echo(line)
    odo = r.get("odometry")
    if odo:
        click.echo(f"  robot odometry: {odo['distance_mm']} mm, {odo['angle_deg']}°, "
                   f"state {odo['state']}")
    _print_link(r)


def _print_link(r: dict[str, Any]) -> None:
    rtt = r.get("rtt_ms") or {}
    st = r.get("stats") or {}
    if rtt.get("samples"):
        click.echo(f"  link: RTT {rtt['min']}/{rtt['mean']:.1f}/{rtt['max']} ms min/mean/max, "
                   f"{st.get('frames_out')} frames out, {st.get('frames_in')} in, "
                   f"{st.get('retries')} retries, {st.get('crc_errors')} CRC errors")


@agv.command("info")
@_agv_command
def info_cmd(uri: str, sim: dict, as_json: bool) -> None:
    """Handshake and show firmware, protocol, robot id, model, battery and link RTT."""
    r = ops.agv_info(uri, **sim)
    if as_json:
        emit_json(r)
        return
    click.echo(f"{r['name']}: pipeless firmware {r['firmware']}, protocol {r['protocol']} "
               f"(host {r['host_protocol']})")
    click.echo(f"  robot id {r['robot_id']}, {r['oi_model']}, capabilities: "
               f"{', '.join(r['capabilities']) or 'none'}")
    t = r.get("telemetry")
    if t:
        soc = "?" if t["soc_pct"] is None else f"{t['soc_pct']:.0f} %"
        click.echo(f"  state {t['fw_state_name']}, OI mode {t['oi_mode']}, battery "
                   f"{t['battery_mv'] / 1000:.2f} V {soc}, pose ({t['x_mm']}, {t['y_mm']}) mm "
                   f"{t['heading_deg']}°")
    for w in r["warnings"]:
        click.echo(f"  warning: {w}")
    _print_link(r)


@agv.command("move")
@_agv_command
@click.option("--distance", type=float, required=True, help="mm; negative = backwards.")
@click.option("--speed", type=click.FloatRange(1, 500), default=100, show_default=True,
              help="mm/s")
@click.option("--accel", type=click.FloatRange(0, 2000), default=0, show_default=True,
              help="mm/s²; 0 = the firmware's ACCEL_MM_S2.")
def move_cmd(uri: str, sim: dict, as_json: bool, distance: float, speed: float,
             accel: float) -> None:
    """Closed-loop straight move on the robot's own odometry (waits for MOVE_DONE)."""
    r = ops.agv_move(uri, distance, speed, accel, **sim)
    emit_json(r) if as_json else _print_result(f"move {_n(distance)} mm at {_n(speed)} mm/s", r)


@agv.command("turn")
@_agv_command
@click.option("--angle", type=float, required=True, help="degrees, counter-clockwise positive.")
@click.option("--speed", type=click.FloatRange(1, 500), default=100, show_default=True,
              help="wheel speed, mm/s")
@click.option("--accel", type=click.FloatRange(0, 2000), default=0, show_default=True,
              help="mm/s²; 0 = the firmware's ACCEL_MM_S2.")
def turn_cmd(uri: str, sim: dict, as_json: bool, angle: float, speed: float,
             accel: float) -> None:
    """Closed-loop turn in place (waits for TURN_DONE)."""
    r = ops.agv_turn(uri, angle, speed, accel, **sim)
    if as_json:
        emit_json(r)
        return
    if r.get("event") == "TURN_DONE" and r.get("detail") is not None:
        r = dict(r, detail=f"{math.degrees(r['detail'] / 1000):.1f}°")
    _print_result(f"turn {_n(angle)}° at {_n(speed)} mm/s", r)


@agv.command("drive")
@_agv_command
@click.option("--left", type=click.FloatRange(-500, 500), required=True, help="mm/s")
@click.option("--right", type=click.FloatRange(-500, 500), required=True, help="mm/s")
@click.option("--for", "duration", type=click.FloatRange(0.01, 600), default=1.0,
              show_default=True, help="seconds to drive before STOP.")
def drive_cmd(uri: str, sim: dict, as_json: bool, left: float, right: float,
              duration: float) -> None:
    """Open-loop wheel speeds for --for seconds, then STOP."""
    r = ops.agv_drive(uri, left, right, duration, **sim)
    if as_json:
        emit_json(r)
        return
    click.echo(f"drove left {_n(left)} / right {_n(right)} mm/s for {_n(duration)} s, stopped")
    if r.get("odometry"):
        o = r["odometry"]
        click.echo(f"  robot odometry: {o['distance_mm']} mm, {o['angle_deg']}°, state {o['state']}")
    _print_link(r)


@agv.command("dock")
@_agv_command
@click.option("--speed", type=click.FloatRange(0, 300), default=0, show_default=True,
              help="mm/s; 0 = the firmware's DOCK_SPEED_MM_S.")
def dock_cmd(uri: str, sim: dict, as_json: bool, speed: float) -> None:
    """Line-following dock from a station's approach pose (waits for DOCKED)."""
    r = ops.agv_dock(uri, speed, **sim)
    emit_json(r) if as_json else _print_result("dock", r)


@agv.command("undock")
@_agv_command
@click.option("--distance", type=click.FloatRange(0, 2000), default=0, show_default=True,
              help="mm to reverse; 0 = the firmware's UNDOCK_MM.")
def undock_cmd(uri: str, sim: dict, as_json: bool, distance: float) -> None:
    """Reverse out of a dock (waits for UNDOCKED)."""
    r = ops.agv_undock(uri, distance, **sim)
    emit_json(r) if as_json else _print_result("undock", r)


@agv.command("param")
@_agv_command
@click.argument("name")
@click.argument("value", type=int, required=False)
def param_cmd(uri: str, sim: dict, as_json: bool, name: str, value: int | None) -> None:
    """Read firmware parameter NAME (such as WATCHDOG_MS), or set it to VALUE."""
    r = ops.agv_param(uri, name, value, **sim)
    if as_json:
        emit_json(r)
        return
    was = "" if r["previous"] is None else f" (was {r['previous']})"
    click.echo(f"{r['param']} = {r['value']}{was}  [default {r['default']}, "
               f"range {r['min']}..{r['max']}]")


_TELEMETRY_COLUMNS = [   # (key in Telemetry.as_dict(), heading, format)
    ("t_ms", "t s", lambda v: f"{v / 1000:.1f}"), ("fw_state_name", "state", str),
    ("distance_mm", "dist mm", str), ("x_mm", "x mm", str), ("y_mm", "y mm", str),
    ("heading_deg", "hdg °", lambda v: f"{v:.1f}"), ("battery_mv", "V", lambda v: f"{v / 1000:.2f}"),
    ("current_ma", "mA", str), ("soc_pct", "SoC %", lambda v: f"{v:.0f}"),
    ("bumps_drops", "bump", lambda v: f"{v:#04x}"), ("cliffs", "cliff L/FL/FR/R", str),
    ("oi_mode", "OI", str),
]


def _telemetry_row(d: dict) -> list[str]:
    d = dict(d, cliffs="/".join(str(d[k]) for k in ("cliff_left", "cliff_front_left",
                                                     "cliff_front_right", "cliff_right")))
    return ["" if d.get(k) is None else fmt(d[k]) for k, _, fmt in _TELEMETRY_COLUMNS]


@agv.command("telemetry")
@_agv_command
@click.option("--count", type=click.IntRange(0), default=10, show_default=True,
              help="frames to show; 0 = until Ctrl-C.")
def telemetry_cmd(uri: str, sim: dict, as_json: bool, count: int) -> None:
    """Show the AGV's telemetry live (a table refreshed at every frame, 5 per second)."""
    if as_json:
        if count == 0:
            raise ValueError("--json needs a finite --count")
        samples: list[dict] = []
        r = ops.stream_telemetry(uri, count, lambda t, c: samples.append(t.as_dict()),
                                 realtime=False, **sim)
        emit_json({"uri": uri, "telemetry": samples, "rtt_ms": r["rtt_ms"],
                   "stats": r["stats"]})
        return
    from rich.console import Console
    from rich.live import Live
    from rich.table import Table

    rows: list[dict] = []

    def table() -> Table:
        tb = Table(title=f"telemetry {uri}", show_lines=False)
        for _, head, _ in _TELEMETRY_COLUMNS:
            tb.add_column(head, justify="right", no_wrap=True)
        for d in rows[-15:]:
            tb.add_row(*_telemetry_row(d))
        return tb

    # The table appears with the first frame: an AGV that cannot be reached leaves only the
    # error, not an empty table above it.
    with ExitStack() as stack:
        live: list[Live] = []

        def show(t: Telemetry, c: AgvClient) -> None:
            rows.append(t.as_dict())
            if not live:
                live.append(stack.enter_context(Live(table(), console=Console(width=max(Console().width, 120)),
                                                     refresh_per_second=8)))
            live[0].update(table())
        # Ctrl-C (the way --count 0 ends) leaves the table as it was and exits 130 by the rule.
        r = ops.stream_telemetry(uri, count, show, realtime=True, **sim)
    click.echo()
    _print_link(r)


@agv.command("link")
@click.argument("uris", nargs=-1, required=True)
@click.option("--for", "duration", type=click.FloatRange(0.1, 3600), default=10.0,
              show_default=True, help="seconds to run.")
@click.option("--idle", is_flag=True, help="Do not move (default: ±200 mm moves back and forth).")
@click.option("--firmware", type=click.Choice(["sil", "avr"]), default="sil", show_default=True,
              help="sim:// only: firmware target.")
@click.option("--seed", type=int, default=0, show_default=True, help="sim:// only.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def link_cmd(uris: tuple[str, ...], duration: float, idle: bool, firmware: str, seed: int,
             as_json: bool) -> None:
    """Measure the radio budget: bytes/s, frames/s and RTT per AGV over --for seconds.

    Several URIs run together (e.g. sim://agv1 sim://agv2 sim://agv3 sim://agv4).
    """
    result: dict[str, Any] = {}
    _run_or_exit(" ".join(uris), lambda: result.update(
        ops.link_budget(list(uris), duration, not idle, firmware=firmware, seed=seed)))
    r = result
    if as_json:
        emit_json(r)
        return
    click.echo(f"{len(r['agvs'])} AGV(s), {r['duration_s']:.1f} s, "
               f"{'idle' if idle else 'moving'}:")
    for n, p in r["agvs"].items():
        rtt = p["rtt_ms"]
        click.echo(f"  {n}: in {p['bytes_in_per_s']} B/s ({p['frames_in_per_s']} frames/s), "
                   f"out {p['bytes_out_per_s']} B/s ({p['frames_out_per_s']} frames/s), "
                   f"RTT {rtt['min']}/{rtt['mean']:.1f}/{rtt['max']} ms, "
                   f"{p['stats']['retries']} retries")
    click.echo(f"  total {r['total_bytes_per_s']} B/s = {r['share_of_57600_baud_pct']} % of "
               f"one 57600 baud line")


@agv.command("key")
@click.option("--key-file", type=click.Path(dir_okay=False), required=True,
              help="The robot's key file (64 hex digits); with --new it is created (mode 0600).")
@click.option("--new", "new", is_flag=True, help="Create --key-file with a fresh random key "
              "(refuses to overwrite one).")
@click.option("--robot-id", type=click.IntRange(1, 254), required=True,
              help="The robot id stored with the key (must match the plant file's robot_id).")
@click.option("--model", type=click.Choice(["create1", "create2"]), default="create1",
              show_default=True, help="The robot's Create model, stored with the key.")
@click.option("--out", type=click.Path(dir_okay=False), default=None,
              help="The EEPROM image to write (Intel HEX; default robot-ID-eeprom.hex).")
@click.option("--port", default=None, help="Also write the image to the Mega on this USB "
              "port with avrdude (its bootloader must support EEPROM writes).")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def key_cmd(key_file: str, new: bool, robot_id: int, model: str, out: str | None,
            port: str | None, as_json: bool) -> None:
    """Write a robot's signing key with its robot id into an EEPROM image (the layout of
    firmware/src/pl_eeprom.h), and with --port onto the robot; make flash KEY_FILE=FILE does
    the same.

    The first timestamp mark is the host's clock now, so no frame signed under the key
    before this write is ever taken. Name the key file in the plant file (agvs: key_file:
    PATH); simulated robots take their key from there."""
    import subprocess

    from ..model.keyfile import KeyFileError, new_key, write_key_file
    from ..protocol.eeprom import eeprom_image, intel_hex
    from ..protocol.signing import wall_timestamp

    if new:
        output_file(key_file, "--key-file")
    output_file(out, "--out")
    try:
        if new:
            write_key_file(key_file, new_key(), comment=f"pipeless signing key of robot {robot_id}")
        key = read_key_file(key_file)
    except KeyFileError as exc:
        fail(str(exc), EXIT_BAD_INPUT)
    mark = wall_timestamp()
    image = eeprom_image(robot_id, 2 if model == "create2" else 1, key, mark)
    path = out or f"robot-{robot_id}-eeprom.hex"
    try:
        with open(path, "w", encoding="ascii") as f:
            f.write(intel_hex(image))
    except OSError as exc:
        fail(f"{path}: cannot write the EEPROM image: {exc.strerror}", EXIT_BAD_INPUT)
    result: dict[str, Any] = {"key_file": key_file, "created": new, "robot_id": robot_id,
                              "model": model, "eeprom_hex": path, "bytes": len(image),
                              "timestamp_mark": mark, "written_to": None}
    if port is not None:
        cmd = ["avrdude", "-p", "atmega2560", "-c", "wiring", "-P", port, "-b", "115200", "-D",
               "-U", f"eeprom:w:{path}:i"]
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except FileNotFoundError:
            fail("avrdude not found: install it (make apt) or write the image with your "
                 "programmer", EXIT_BAD_INPUT)
        except subprocess.TimeoutExpired:
            fail(f"{port}: avrdude did not finish in 120 s", EXIT_UNREACHABLE)
        if r.returncode != 0:
            last = (r.stderr.strip().splitlines() or ["no output"])[-1]
            fail(f"{port}: avrdude could not write the EEPROM: {last}", EXIT_UNREACHABLE)
        result["written_to"] = port
    if as_json:
        emit_json(result)
        return
    click.echo(f"{'created ' if new else ''}{key_file}: key of robot {robot_id} ({model}); "
               f"EEPROM image {path} ({len(image)} bytes)"
               + (f", written to the Mega on {port}" if port else
                  f"; write it with `make flash PORT=... KEY_FILE={key_file} ROBOT_ID={robot_id}` "
                  f"or `pipeless agv key ... --port PORT`"))


COMMANDS = [agv]
