"""Serve a whole simulated plant where a *hardware* plant file says the hardware is.

`pipeless sim serve --plant HW.yaml` reads a plant file written for real hardware and puts
a simulated stand-in behind every resource it names, in REAL time (or K times faster with
`--time-scale K`, for loopback tests whose other processes run at the same scale):

* every AGV (the real firmware on a simulated Create) behind its link URI:
  ``serial://socket://HOST:PORT`` → a TCP listener on HOST:PORT (one client at a time, like
  a serial cable); ``serial:///some/path`` → a pseudo-terminal with a symlink at that path;
  ``udp://HOST:PORT`` → a UDP socket bound there, answering whoever last wrote to it (an
  XBee Wi-Fi module);
* the plant PLC (``stations_driver: {type: plc-tcp, host, port, framing}``) → PlcSimServer
  on that address with that framing;
* the ceiling camera (``camera: {source: http://HOST:PORT/PATH, calibration: FILE}``) →
  frames rendered from the simulator's ground truth through that calibration, streamed as
  MJPEG over HTTP at ``rate_hz`` (what IP cameras serve; cv2.VideoCapture reads it too).

Then `pipeless run RECIPE --plant HW.yaml` in another process drives it exactly as it would
drive the real plant: the loopback proof of the hardware path. This is a real-time server,
one of the few places allowed its own loop and threads (camera rendering runs in a worker
thread so that a 30 ms render never delays the AGV links).
"""

from __future__ import annotations

import errno
import json
import queue
import select
import socket
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..link import LinkError, parse_uri
from ..link.pty_bridge import PtyBridge
from ..model.camera import CameraConfigError, camera_config
from ..model.clock import plant_epoch, plant_monotonic, use_clock_file
from ..model.plant import Plant, load_plant
from ..stations import Framing, PlcSimServer, StationError
from ..vision import CameraModel, CameraModelError, Realism, SceneRenderer
from ..vision.mjpeg import MjpegServer, parse_http_url
from ..vision.sources import SourceError
from . import make_sim


class ServeError(RuntimeError):
    """A resource of the plant file cannot be served (names it and why). Exit 2 by the rule in
    cli.py also when this host will not listen where the file says (a port someone else holds,
    an address it does not have): the file names the address, and editing it is the fix."""

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(message)
        self.exit_code = exit_code


# --------------------------------------------------------------------------- AGV bridges
class _TcpBridge:
    """socket://HOST:PORT — the AGV's serial line as a TCP server, one client at a time."""

    def __init__(self, name: str, host: str, port: int, transport) -> None:
        self.name, self.transport = name, transport
        self.label = f"tcp {host}:{port}"
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.listener.bind((host, port))
        except OSError as exc:
            self.listener.close()
            raise ServeError(f"AGV {name}: cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self.listener.listen(1)
        self.listener.setblocking(False)
        self.conn: socket.socket | None = None
        self.bytes_in = self.bytes_out = self.dropped = self.clients = 0

    def fds(self) -> list:
        return [self.listener] + ([self.conn] if self.conn is not None else [])

    def pump(self) -> None:
        try:
            conn, _ = self.listener.accept()
            if self.conn is not None:  # a new client takes over the line (the old one left)
                self.conn.close()
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.conn = conn
            self.clients += 1
        except (BlockingIOError, InterruptedError):
            pass
        if self.conn is not None:
            while True:
                try:
                    data = self.conn.recv(4096)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    data = b""
                if not data:
                    self.conn.close()
                    self.conn = None
                    break
                self.bytes_in += len(data)
                self.transport.write(data)
        out = self.transport.read()
        if out:
            if self.conn is None:
                self.dropped += len(out)   # nobody listening: the bytes are lost, as on air
                return
            try:
                n = self.conn.send(out)
            except (BlockingIOError, InterruptedError):
                n = 0
            except OSError:
                n = 0
                self.conn.close()
                self.conn = None
            self.bytes_out += n
            self.dropped += len(out) - n

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
        self.listener.close()


class _UdpBridge:
    """udp://HOST:PORT — an XBee Wi-Fi module: datagrams in, answers to the last sender."""

    def __init__(self, name: str, host: str, port: int, transport) -> None:
        self.name, self.transport = name, transport
        self.label = f"udp {host}:{port}"
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise ServeError(f"AGV {name}: cannot bind UDP {host}:{port}: {exc.strerror or exc}") from None
        self.sock.setblocking(False)
        self.peer: tuple | None = None
        self.bytes_in = self.bytes_out = self.dropped = self.clients = 0

    def fds(self) -> list:
        return [self.sock]

    def pump(self) -> None:
        while True:
            try:
                data, src = self.sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                break
            if src != self.peer:
                self.clients += 1
            self.peer = src
            self.bytes_in += len(data)
            self.transport.write(data)
        out = self.transport.read()
        if out:
            if self.peer is None:
                self.dropped += len(out)
                return
            for i in range(0, len(out), 1024):   # XBee datagrams are small
                try:
                    self.sock.sendto(out[i:i + 1024], self.peer)
                    self.bytes_out += len(out[i:i + 1024])
                except OSError:
                    self.dropped += len(out[i:i + 1024])

    def close(self) -> None:
        self.sock.close()


class _PtyLinkBridge:
    """serial:///path — a pseudo-terminal, with a symlink at the path the plant file names."""

    def __init__(self, name: str, path: str, transport) -> None:
        self.name, self.transport = name, transport
        self.link = Path(path)
        if self.link.parts[:2] == ("/", "dev"):
            raise ServeError(f"AGV {name}: will not put a simulated robot at {path} (under /dev, "
                             f"where real devices live); use a path such as /tmp/pipeless/{name}")
        if self.link.exists() and not self.link.is_symlink():
            raise ServeError(f"AGV {name}: {path} exists and is not a symlink; refusing to replace "
                             f"a real device (use a path such as /tmp/pipeless/{name})")
        self.bridge = PtyBridge()
        try:
            self.link.parent.mkdir(parents=True, exist_ok=True)
            if self.link.is_symlink():
                self.link.unlink()
            self.link.symlink_to(self.bridge.path)
        except OSError as exc:
            self.bridge.close()
            raise ServeError(f"AGV {name}: cannot create {path} → {self.bridge.path}: "
                             f"{exc.strerror or exc}") from None
        self.label = f"pty {path} → {self.bridge.path}"
        self.clients = 0

    @property
    def bytes_in(self) -> int:
        return self.bridge.bytes_to_agv

    @property
    def bytes_out(self) -> int:
        return self.bridge.bytes_from_agv

    @property
    def dropped(self) -> int:
        return self.bridge.dropped_from_agv

    def fds(self) -> list:
        return [self.bridge.master]

    def pump(self) -> None:
        self.bridge.pump(self.transport)

    def close(self) -> None:
        try:
            if self.link.is_symlink():
                self.link.unlink()
        except OSError:
            pass
        self.bridge.close()


def _bridge_for(spec, transport):
    try:
        lk = parse_uri(spec.uri)
    except LinkError as exc:
        raise ServeError(f"AGV {spec.name}: {exc}") from None
    if lk.scheme == "sim":
        raise ServeError(f"AGV {spec.name}: uri {spec.uri} is simulated already; sim serve --plant "
                         f"serves hardware plant files (serial://socket://…, serial:///path, udp://…)")
    if lk.scheme == "udp":
        return _UdpBridge(spec.name, lk.target, int(lk.port or 0), transport)
    if lk.is_pyserial_url:
        inner, _, rest = lk.target.partition("://")
        if inner.lower() != "socket":
            raise ServeError(f"AGV {spec.name}: cannot serve {inner}:// links; use "
                             f"serial://socket://HOST:PORT, serial:///path or udp://HOST:PORT")
        host, _, port = rest.split("?")[0].rpartition(":")
        return _TcpBridge(spec.name, host, int(port), transport)
    return _PtyLinkBridge(spec.name, lk.target, transport)


# --------------------------------------------------------------------------- camera
class _CameraServer:
    """Renders the ground truth through the plant's calibration and streams MJPEG."""

    def __init__(self, plant: Plant, seed: int) -> None:
        try:
            cam = camera_config(plant)
        except CameraConfigError as exc:
            raise ServeError(str(exc)) from None
        if not str(cam.source).startswith("http://"):
            raise ServeError(f"camera: can only serve an http:// MJPEG source, the plant file has "
                             f"{cam.source!r}")
        try:
            host, port, path = parse_http_url(str(cam.source))
            self.model = CameraModel.load(cam.calibration)
            self.server = MjpegServer(host, port, path.split("?")[0])
        except (SourceError, CameraModelError) as exc:
            raise ServeError(f"camera: {exc}") from None
        self.renderer = SceneRenderer(plant, self.model, Realism(), seed=seed)
        self.rng = np.random.default_rng(seed)
        self.period = 1.0 / cam.rate_hz
        self.next_t = 0.0
        self.frames = 0
        self.dropped = 0        # frames due while the renderer was still busy
        self.jobs: queue.Queue = queue.Queue(maxsize=1)
        self._thread = threading.Thread(target=self._work, name="camera-render", daemon=True)
        self._thread.start()

    @property
    def label(self) -> str:
        return self.server.url

    def capture(self, now: float, poses: dict, captured: float) -> None:
        """Called by the server loop: a frame is due every period (skipped while busy)."""
        if now < self.next_t:
            return
        self.next_t = max(self.next_t + self.period, now)
        try:
            self.jobs.put_nowait((now, captured, poses))
        except queue.Full:
            self.dropped += 1   # the renderer is behind: drop this frame, as a busy camera would

    def _work(self) -> None:
        while True:
            job = self.jobs.get()
            if job is None:
                return
            t, wall, poses = job
            img, _truth = self.renderer.render(poses, self.rng, t)
            self.server.publish_image(img, captured=wall)   # stamped with the capture instant
            self.frames += 1

    def close(self) -> None:
        try:
            self.jobs.put(None, timeout=1.0)
        except queue.Full:
            pass
        self._thread.join(timeout=2)
        self.server.close()


# --------------------------------------------------------------------------- the server
def sim_plant_of(plant: Plant) -> Plant:
    """The same plant with every AGV simulated (sim://NAME) and the stations simulated."""
    return replace(plant, agvs=[replace(a, uri=f"sim://{a.name}") for a in plant.agvs],
                   camera="sim", stations_driver="sim")


def serve_plant(plant_path: str | Path, *, seed: int = 0, firmware: str = "sil",
                duration: float | None = None, motor_speed: float = 200.0,
                on_ready: Callable[[dict], None] = print,
                should_stop: Callable[[], bool] = lambda: False, tick: float = 0.002,
                truth_path: str | Path | None = None, truth_period_s: float = 0.1,
                time_scale: float = 1.0, clock_path: str | Path | None = None) -> dict[str, Any]:
    """Serve every resource of a hardware plant file in real time (module docstring).

    Calls on_ready({resource: where}) once everything listens; serves until `duration`
    seconds or should_stop(); returns per-resource statistics. With `truth_path`, writes
    the simulator's ground truth as JSON lines {"wall": epoch s (plant time, `model.clock.plant_epoch`), "sim_t", "lag_s" (how far
    the simulation is behind real time), "poses": {agv: [x, y, heading_rad]}, "wheels":
    {agv: [left, right]} (the wheels' real speeds, mm/s), "commanded": {agv: [left, right]}
    (what the Create's OI was last told, mm/s)} every
    truth_period_s — what a motion-capture system would give a lab, and
    what lets a loopback test measure real hand-over errors of the host's run.

    With `clock_path`, the world's time is published there (model/plant_clock.py) and runs
    up to `time_scale` times faster than the wall clock, governed by `_RateGovernor`."""
    plant = load_plant(plant_path)
    sim = make_sim([a.name for a in plant.agvs], plant=sim_plant_of(plant), seed=seed,
                   firmware=firmware)
    bridges: list = []
    plc = camera = None
    try:
        for spec in plant.agvs:
            bridges.append(_bridge_for(spec, sim.transport(spec.name)))
        plc = _start_plc(plant.stations_driver, motor_speed)
        if plant.camera not in (None, "sim"):
            camera = _CameraServer(plant, seed)
        id_of = {a.name: a.robot_id for a in plant.agvs}
        ready = {b.name: b.label for b in bridges}
        if plc is not None:
            ready["plc"] = f"tcp {plc.host}:{plc.port}"
        if camera is not None:
            ready["camera"] = camera.label
        truth = open(truth_path, "w", encoding="utf-8") if truth_path else None
        next_truth = 0.0
        max_lag = 0.0
        governor = None
        if clock_path is not None:
            governor = _RateGovernor(use_clock_file(clock_path, create_rate=time_scale), time_scale)
            ready["clock"] = f"{clock_path} (up to {time_scale:g}× the wall clock)"
        on_ready(ready)
        t0 = plant_monotonic()
        # Epoch time of plant instant t is epoch0 + t: frames and truth records are stamped
        # with the instant whose poses they hold, not with when the (possibly late) loop
        # got round to them.
        epoch0 = plant_epoch() - (plant_monotonic() - t0)
        while True:
            now = plant_monotonic() - t0
            if (duration is not None and now >= duration) or should_stop():
                break
            for b in bridges:
                b.pump()                 # host bytes in before the step, so they arrive in it
            lag = now - sim.now          # how far the simulation fell behind real time
            max_lag = max(max_lag, lag)
            sim.advance_to(now)
            for b in bridges:
                b.pump()                 # and the AGVs' answers out at once
            if camera is not None:
                camera.capture(now, {id_of[n]: p for n, p in sim.ground_truth().items()},
                               epoch0 + sim.now)
            if governor is not None:
                governor.step(lag, camera)
            if truth is not None and now >= next_truth:
                next_truth = now + truth_period_s
                _write_truth(truth, sim, lag, epoch0 + sim.now)
            fds = [fd for b in bridges for fd in b.fds()]
            try:
                select.select(fds, [], [], tick)
            except (OSError, ValueError) as exc:  # a descriptor closed under us: next round
                if getattr(exc, "errno", None) not in (None, errno.EBADF, errno.EINTR):
                    raise
        served = plant_monotonic() - t0
        if truth is not None:
            truth.close()
        out = _served_figures(plant, served, max_lag, bridges, plc, camera)
        if governor is not None:
            out["clock"] = governor.figures(served)
        return out
    finally:
        for b in bridges:
            b.close()
        if plc is not None:
            plc.stop()
        if camera is not None:
            camera.close()
        sim.close()


class _RateGovernor:
    """The rate of a time-scaled world: lowered while this machine cannot keep up — the
    camera drops frames (its renderer or a client reading the stream falls behind), or the
    simulation loop comes round late on average or stalls — since every process of the run
    would then see the others late; raised again towards the maximum while it keeps up."""

    PERIOD_S = 0.5          # wall seconds between two decisions
    MEAN_LAG_WALL_S = 0.01  # the loop comes round every ~2 ms when it keeps up
    STALL_WALL_S = 0.1      # one round this late is a stall
    DOWN, UP = 0.75, 1.1

    def __init__(self, clock, max_rate: float) -> None:
        self.clock, self.max_rate = clock, float(max_rate)
        self.rate = self.max_rate
        self.lowest = self.rate
        self.changes = 0
        self.slowed = {"camera": 0, "loop": 0, "stall": 0}
        self._next = time.monotonic() + self.PERIOD_S
        self._lags: list[float] = []
        self._dropped = 0
        self._t0 = time.monotonic()

    def step(self, lag_s: float, camera) -> None:
        self._lags.append(lag_s)
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.PERIOD_S
        dropped = camera.dropped + camera.server.missed if camera is not None else 0
        why = None
        if dropped > self._dropped:
            why = "camera"
        elif max(self._lags) / self.rate > self.STALL_WALL_S:
            why = "stall"
        elif sum(self._lags) / len(self._lags) / self.rate > self.MEAN_LAG_WALL_S:
            why = "loop"
        self._lags, self._dropped = [], dropped
        if why is not None:
            self.slowed[why] += 1
        rate = max(1.0, self.rate * self.DOWN) if why else min(self.max_rate, self.rate * self.UP)
        if rate != self.rate:
            self.rate = rate
            self.lowest = min(self.lowest, rate)
            self.changes += 1
            self.clock.set_rate(rate)

    def figures(self, served_s: float) -> dict[str, Any]:
        return {"max_rate": self.max_rate, "lowest_rate": round(self.lowest, 3),
                "rate_changes": self.changes, "final_rate": round(self.rate, 3),
                "mean_rate": round(served_s / max(1e-9, time.monotonic() - self._t0), 3),
                "slowed_by": dict(self.slowed)}


def _start_plc(drv, motor_speed: float) -> "PlcSimServer | None":
    """The simulated PLC listening where a plc-tcp stations driver expects it (None for
    any other driver)."""
    if not (isinstance(drv, dict) and drv.get("type") == "plc-tcp"):
        return None
    try:
        plc = PlcSimServer(framing=Framing(drv.get("framing"), "stations_driver.framing"),
                           host=str(drv.get("host", "127.0.0.1")), port=int(drv.get("port", 8000)),
                           motor_speed=motor_speed)
        plc.start()
    except OSError as exc:
        raise ServeError(f"PLC: cannot listen on {drv.get('host')}:{drv.get('port')}: "
                         f"{exc.strerror or exc}") from None
    except StationError as exc:
        raise ServeError(f"PLC: {exc}") from None
    return plc


def _write_truth(out, sim, lag: float, wall: float) -> None:
    """One ground-truth line (serve_plant's docstring has the format)."""
    poses = {n: [round(p.x, 2), round(p.y, 2), round(p.theta, 5)] for n, p in sim.ground_truth().items()}
    robots = {n: sim.robots[n] for n in poses}
    wheels = {n: [round(w, 1) for w in r.wheel_speeds] for n, r in robots.items()}
    commanded = {n: [round(w, 1) for w in r.commanded_wheels] for n, r in robots.items()}
    out.write(json.dumps({"wall": round(wall, 4), "sim_t": round(sim.now, 4), "lag_s": round(lag, 4),
                          "poses": poses, "wheels": wheels, "commanded": commanded}) + "\n")
    out.flush()


def _served_figures(plant: Plant, served: float, max_lag: float, bridges, plc, camera) -> dict[str, Any]:
    """Per-resource statistics of a serve."""
    out: dict[str, Any] = {"served_s": round(served, 3), "plant": plant.name,
                           "max_lag_s": round(max_lag, 4), "agvs": {
        b.name: {"where": b.label, "clients": b.clients, "bytes_to_agv": b.bytes_in,
                 "bytes_from_agv": b.bytes_out, "dropped_from_agv": b.dropped} for b in bridges}}
    if plc is not None:
        out["plc"] = {"connections": plc.connections, "commands": len(plc.log)}
    if camera is not None:
        out["camera"] = {"frames": camera.frames, "clients": camera.server.clients}
    return out
