"""One-shot operations on one AGV by URI: the functions behind `pipeless agv …`.

Each opens a session (a simulated plant for sim:// URIs, real time otherwise), does one
thing, and returns a plain dict (JSON-ready). Errors are AgvError/LinkError/ValueError with
messages that name the URI; the command layer maps them to exit codes.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from ..protocol import PARAMS, PROTOCOL_VERSION, enum_name
from ..agv.client import AgvClient
from ..agv.command import Command
from ..agv.telemetry import Telemetry
from . import SessionTimeout, open_session


def _session(uri: str, sim_options: dict[str, Any], realtime: bool = False):
    return open_session([uri], realtime=realtime, **sim_options)


def _first_telemetry(s, c: AgvClient, timeout: float = 1.5) -> Telemetry | None:
    try:
        s.run_until(lambda: c.telemetry is not None, timeout, "first telemetry")
    except SessionTimeout:
        return None
    return c.telemetry


def _telemetry_after(s, c: AgvClient, timeout: float = 1.0) -> Telemetry | None:
    """The first telemetry sent after now (the latest one if none comes in time)."""
    n = c.stats.telemetry
    try:
        s.run_until(lambda: c.stats.telemetry > n, timeout, "telemetry after the command")
    except SessionTimeout:
        pass
    return c.telemetry


def _link_summary(s, c: AgvClient) -> dict[str, Any]:
    st = c.stats.as_dict(s.now)
    ms = lambda v: None if v is None else round(v * 1000, 2)   # noqa: E731
    return {"rtt_ms": {"min": ms(c.stats.rtt_min), "mean": ms(c.stats.rtt_mean),
                       "max": ms(c.stats.rtt_max), "samples": c.stats.rtt_samples},
            "stats": st}


def describe_info(info: dict[str, Any]) -> dict[str, Any]:
    caps = info.get("capabilities", 0)
    return {"protocol": f"{info.get('proto_major')}.{info.get('proto_minor')}",
            "firmware": f"{info.get('fw_major')}.{info.get('fw_minor')}.{info.get('fw_patch')}",
            "robot_id": info.get("robot_id"),
            "oi_model": enum_name("oi_model", info.get("oi_model", 0), "UNKNOWN"),
            "capabilities": [enum_name("capability", b, f"BIT{b}")
                             for b in range(16) if caps >> b & 1]}


def agv_info(uri: str, **sim_options: Any) -> dict[str, Any]:
    """Handshake, then report firmware/protocol, robot id, model, capabilities, the first
    telemetry and the link's round-trip times."""
    with _session(uri, sim_options) as s:
        c = s.client()
        t = _first_telemetry(s, c)
        s.run_for(0.6)   # a few keep-alive round trips for the RTT figures
        out = {"uri": uri, "name": c.name,
               "host_protocol": f"{PROTOCOL_VERSION[0]}.{PROTOCOL_VERSION[1]}",
               **describe_info(c.info or {}), "warnings": list(c.warnings),
               "telemetry": t.as_dict() if t else None}
        out.update(_link_summary(s, c))
        return out


def _run_command(uri: str, sim_options: dict[str, Any], make: Callable[[AgvClient], Command],
                 timeout: float) -> dict[str, Any]:
    with _session(uri, sim_options) as s:
        c = s.client()
        before = _first_telemetry(s, c)
        cmd = s.wait(make(c), timeout)
        # one fresh telemetry after the end, for the odometry the robot itself measured
        after = _telemetry_after(s, c)
        out = {"uri": uri, **cmd.as_dict()}
        if before is not None and after is not None:
            out["odometry"] = {
                "distance_mm": after.distance_mm - before.distance_mm,
                "angle_deg": round(math.degrees((after.angle_mrad - before.angle_mrad) / 1000), 2),
                "pose_mm_deg": [after.x_mm, after.y_mm, round(math.degrees(after.heading_rad), 2)],
                "state": after.state}
        out.update(_link_summary(s, c))
        cmd.result()   # raise CommandError after we have the figures
        return out


def agv_stop(uri: str, timeout: float = 3.0, **sim_options: Any) -> dict[str, Any]:
    """Handshake (a new session already stops any motion in the firmware), then STOP until it
    is acknowledged; the robot id and the state the robot reports after it. `timeout` bounds
    the handshake too: whoever stops the plant is told within it which robot does not answer."""
    with _session(uri, {"handshake_timeout": timeout, **sim_options}) as s:
        c = s.client()
        cmd = s.execute(c.stop(), timeout)
        t = _telemetry_after(s, c)
        return {"uri": uri, "robot_id": (c.info or {}).get("robot_id"), **cmd.as_dict(),
                "state": t.state if t else None}


def agv_move(uri: str, distance_mm: float, speed_mm_s: float = 100, accel_mm_s2: float = 0,
             timeout: float | None = None, **sim_options: Any) -> dict[str, Any]:
    """Closed-loop straight move; waits for MOVE_DONE."""
    limit = timeout or 10.0 + 3 * abs(distance_mm) / max(1.0, abs(speed_mm_s))
    return _run_command(uri, sim_options, lambda c: c.move(distance_mm, speed_mm_s, accel_mm_s2),
                        limit)


def agv_turn(uri: str, angle_deg: float, speed_mm_s: float = 100, accel_mm_s2: float = 0,
             timeout: float | None = None, **sim_options: Any) -> dict[str, Any]:
    """Closed-loop turn in place, degrees CCW at the interface; waits for TURN_DONE."""
    arc = abs(math.radians(angle_deg)) * 130.0   # wheel path, half a ~260 mm wheelbase
    limit = timeout or 10.0 + 3 * arc / max(1.0, abs(speed_mm_s))
    return _run_command(uri, sim_options,
                        lambda c: c.turn(math.radians(angle_deg), speed_mm_s, accel_mm_s2), limit)


def agv_dock(uri: str, speed_mm_s: float = 0, timeout: float = 40.0,
             **sim_options: Any) -> dict[str, Any]:
    """Line-following dock from the approach pose; waits for DOCKED or DOCK_FAILED."""
    return _run_command(uri, sim_options, lambda c: c.dock(speed_mm_s), timeout)


def agv_undock(uri: str, distance_mm: float = 0, timeout: float = 30.0,
               **sim_options: Any) -> dict[str, Any]:
    return _run_command(uri, sim_options, lambda c: c.undock(distance_mm), timeout)


def agv_drive(uri: str, left_mm_s: float, right_mm_s: float, duration_s: float = 1.0,
              **sim_options: Any) -> dict[str, Any]:
    """Open-loop wheel speeds for duration_s seconds, then STOP."""
    if duration_s <= 0:
        raise ValueError(f"--for must be positive, got {duration_s}")
    with _session(uri, sim_options) as s:
        c = s.client()
        before = _first_telemetry(s, c)
        drive = s.execute(c.drive(left_mm_s, right_mm_s), 5.0)
        s.run_for(duration_s)
        stop = s.execute(c.stop(), 5.0)
        n = c.stats.telemetry
        s.run_until(lambda: c.stats.telemetry > n + 1, 2.0, "telemetry after STOP")
        after = c.telemetry
        out = {"uri": uri, "drive": drive.as_dict(), "stop": stop.as_dict(),
               "duration_s": duration_s}
        if before is not None and after is not None:
            out["odometry"] = {"distance_mm": after.distance_mm - before.distance_mm,
                               "angle_deg": round(math.degrees(
                                   (after.angle_mrad - before.angle_mrad) / 1000), 2),
                               "state": after.state}
        out.update(_link_summary(s, c))
        return out


def agv_param(uri: str, name: str, value: int | None = None,
              **sim_options: Any) -> dict[str, Any]:
    """Read a firmware parameter, or set it and read back the value in force."""
    key = name.strip().upper()
    if key not in PARAMS:
        raise ValueError(f"unknown parameter {name!r}; known: {', '.join(sorted(PARAMS))}")
    spec = PARAMS[key]
    if value is not None and not spec.min <= value <= spec.max:
        raise ValueError(f"parameter {key} = {value} is outside {spec.min}..{spec.max}")
    with _session(uri, sim_options) as s:
        c = s.client()
        previous = None
        if value is not None:
            previous = s.execute(c.get_param(key), 5.0).value
            s.execute(c.set_param(key, value), 5.0)
        got = s.execute(c.get_param(key), 5.0)
        return {"uri": uri, "param": key, "value": got.value, "previous": previous,
                "default": spec.default, "min": spec.min, "max": spec.max}


def stream_telemetry(uri: str, count: int, on_sample: Callable[[Telemetry, AgvClient], None],
                     realtime: bool = True, timeout_per_sample: float = 2.0,
                     **sim_options: Any) -> dict[str, Any]:
    """Call on_sample for each of the next `count` TELEMETRY frames (0 = until interrupted)."""
    with _session(uri, sim_options, realtime=realtime) as s:
        c = s.client()
        seen = 0
        last_n = c.stats.telemetry
        while count <= 0 or seen < count:
            s.run_until(lambda: c.stats.telemetry > last_n, timeout_per_sample,
                        "next telemetry")
            last_n = c.stats.telemetry
            seen += 1
            on_sample(c.telemetry, c)
        out = {"uri": uri, "samples": seen}
        out.update(_link_summary(s, c))
        return out


def link_budget(uris: list[str], duration_s: float = 10.0, moving: bool = True,
                **sim_options: Any) -> dict[str, Any]:
    """Run AGVs for duration_s (moving back and forth ±200 mm at 150 mm/s when `moving`)
    and report the radio traffic each one used: bytes/s each way, frames, RTT, errors."""
    if duration_s <= 0:
        raise ValueError(f"--for must be positive, got {duration_s}")
    with open_session(list(uris), **sim_options) as s:
        t0 = s.now
        base = {n: (c.stats.bytes_in, c.stats.bytes_out, c.stats.frames_in, c.stats.frames_out)
                for n, c in s.clients.items()}
        current: dict[str, Command] = {}
        direction = {n: 1 for n in s.clients}

        def drive_pattern(now: float) -> None:
            if not moving:
                return
            for n, c in s.clients.items():
                cmd = current.get(n)
                if cmd is None or cmd.finished:
                    current[n] = c.move(200 * direction[n], 150)
                    direction[n] = -direction[n]

        s.add_hook(drive_pattern)
        s.run_until(lambda: s.now - t0 >= duration_s, duration_s + 5, "link budget run")
        span = s.now - t0
        per = {}
        for n, c in s.clients.items():
            b_in, b_out, f_in, f_out = base[n]
            st = c.stats
            per[n] = {"bytes_in_per_s": round((st.bytes_in - b_in) / span, 1),
                      "bytes_out_per_s": round((st.bytes_out - b_out) / span, 1),
                      "frames_in_per_s": round((st.frames_in - f_in) / span, 2),
                      "frames_out_per_s": round((st.frames_out - f_out) / span, 2),
                      **_link_summary(s, c)}
        total_in = sum(p["bytes_in_per_s"] for p in per.values())
        total_out = sum(p["bytes_out_per_s"] for p in per.values())
        return {"duration_s": round(span, 3), "moving": moving, "agvs": per,
                "total_bytes_per_s": round(total_in + total_out, 1),
                # 8N1: 10 bits per byte on the air/serial line
                "share_of_57600_baud_pct": round(100 * (total_in + total_out) * 10 / 57600, 2)}
