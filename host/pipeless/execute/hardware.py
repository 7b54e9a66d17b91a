"""The hardware side of `pipeless run`: open what a hardware plant file names, or say why not.

    hw = open_hardware(plant, on_command=..., dt=0.01)    # raises HardwareError
    hw.session, hw.agvs, hw.vision_loop, hw.driver ...    # RunResources, as the sim set-up builds
    hw.close()

Each resource is checked before any robot moves, cheapest first, and every failure names
the resource and the plant-file line that configures it:

1. the stations driver — for plc-tcp, one status request to the PLC (is it reachable, does
   it answer in the configured framing);
2. the camera — the calibration file loads and has a floor pose, the source opens and
   delivers a first frame of the calibrated size;
3. every AGV link — the transport opens (serial port present, TCP bridge listening) and the
   firmware answers the handshake.

The plant file's camera section is read by pipeless.model.camera.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..agv import AgvError
from ..link import LinkError, UriError, parse_uri
from ..model.camera import CameraConfig, CameraConfigError, camera_config
from ..model.clock import plant_epoch
from ..model.plant import Plant, plant_line
from ..session import Session
from ..stations import StationError, driver_for_plant
from ..stations.framing import OK, STATUS_TEXT, Request
from ..vision import CameraModel, CameraModelError, Localizer
from ..vision.latest_frame import LatestFrame
from ..vision.mjpeg import MjpegStreamSource
from ..vision.sources import SourceError, open_source
from ..vda5050 import MqttEndpoint, VdaError, parse_broker_uri
from ..vda5050.master import VehicleEdge
from .agv_runtime import AgvRuntime
from .resources import RunResources
from .vda_agv import VdaAgv
from .vision_loop import VisionLoop

CAMERA_OPEN_S = 5.0
PLC_CHECK_S = 2.0
VEHICLE_ONLINE_S = 20.0


class HardwareError(RuntimeError):
    """A hardware resource is missing or misconfigured; the message names it and its line."""


# --------------------------------------------------------------------------- the parts
def open_hardware(plant: Plant, *, on_command: Callable | None = None, dt: float = 0.01,
                  vision: bool = True, handshake_s: float | None = None) -> RunResources:
    """Check and open every resource of a hardware plant (module docstring)."""
    driver = open_stations(plant)
    vision_loop = None
    cam = None
    try:
        # Vehicles behind a broker see with their own camera process (`pipeless locate
        # --publish`): the run opens the plant's camera only for AGVs it drives directly.
        if vision and any(not a.uri.startswith("vda5050://") for a in plant.agvs):
            try:
                cam = camera_config(plant)
            except CameraConfigError as exc:
                raise HardwareError(str(exc)) from None
            vision_loop = open_camera(plant, cam)
        brokers, vehicles = open_vehicles(plant, on_command=on_command)
        try:
            session, agvs = open_agvs(plant, on_command=on_command, dt=dt, handshake_s=handshake_s)
        except BaseException:
            for endpoint in brokers:
                endpoint.close()
            raise
    except BaseException:
        if vision_loop is not None:
            vision_loop.source.close()
        driver.close()
        raise
    return RunResources(session, {**agvs, **vehicles}, driver, vision_loop, truth=None, camera=cam,
                        brokers=brokers)


def open_stations(plant: Plant):
    """The stations driver, with the PLC proven reachable (plc-tcp)."""
    spec = plant.stations_driver
    try:
        driver = driver_for_plant(plant)
    except StationError as exc:
        raise HardwareError(f"{plant_line(plant, ('stations_driver',))}: {exc}") from None
    if isinstance(spec, dict) and spec.get("type") == "plc-tcp":
        where = plant_line(plant, ("stations_driver", "host"), "stations_driver")
        try:
            check_plc(driver)
        except HardwareError as exc:
            driver.close()
            raise HardwareError(f"{exc} — configured at {where}") from None
    return driver


def check_plc(driver, timeout_s: float = PLC_CHECK_S) -> None:
    """One blocking status request (device 1) in the driver's framing: reachable and sane."""
    addr = f"{driver.host}:{driver.port}"
    cap = driver.framing.max_reply_bytes
    try:
        with socket.create_connection(driver.address, timeout=timeout_s) as s:
            s.sendall(driver.framing.encode_request(Request(1, "status")))
            buf, deadline = bytearray(), time.monotonic() + timeout_s
            while driver.framing.reply_end(buf) is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise socket.timeout
                if len(buf) > cap:
                    raise HardwareError(f"PLC at {addr} sent {len(buf)} bytes without a complete reply "
                                        f"in the configured framing ({driver.framing.kind}; wrong "
                                        f"terminator?)")
                s.settimeout(left)
                chunk = s.recv(4096)
                if not chunk:
                    break
                buf += chunk
            buf = bytes(buf)
    except socket.timeout:
        raise HardwareError(f"PLC at {addr} unreachable: no answer within {timeout_s:g} s") from None
    except OSError as exc:
        raise HardwareError(f"PLC at {addr} unreachable: {exc.strerror or exc}") from None
    try:
        reply = driver.framing.decode_reply(buf)
    except StationError as exc:
        raise HardwareError(f"PLC at {addr} answered, but not in the configured framing "
                            f"({driver.framing.kind}): {exc}") from None
    if reply.status not in STATUS_TEXT:
        raise HardwareError(f"PLC at {addr}: something answered, but not a PLC in the configured "
                            f"framing ({driver.framing.kind}): reply bytes {buf[:16].hex(' ')}")
    if reply.status != OK:
        raise HardwareError(f"PLC at {addr} answered a status request with error {reply.status} "
                            f"({reply.text or STATUS_TEXT[reply.status]})")


def open_camera(plant: Plant, cam: CameraConfig):
    """Calibration + source + localizer → VisionLoop, with a first frame proven."""
    if cam.calibration is None:
        raise HardwareError(f"{plant_line(plant, ('camera',))}: camera needs 'calibration' "
                            f"(a camera model from `pipeless calibrate`, e.g. calibration/camera.yaml)")
    cal_where = plant_line(plant, ("camera", "calibration") if isinstance(plant.camera, dict)
                           else ("camera",), "camera.calibration")
    try:
        model = CameraModel.load(cam.calibration)
    except CameraModelError as exc:
        raise HardwareError(f"{cal_where}: {exc}") from None
    if not model.has_pose:
        raise HardwareError(f"{cal_where}: {cam.calibration} has no floor pose; run the floor-mapping "
                            f"step of `pipeless calibrate` (--floor-board or --floor-points)")
    src_where = plant_line(plant, ("camera", "source") if isinstance(plant.camera, dict)
                           else ("camera",), "camera.source")
    spec = cam.source
    try:
        if isinstance(spec, str) and spec.startswith("http://"):
            # Frames of another size than the calibration's are refused by their header,
            # undecoded, in the reader's worker thread.
            source = MjpegStreamSource(spec, latency_s=cam.latency_s,
                                       expect_size=(model.width, model.height)).open(CAMERA_OPEN_S)
            first = None
        else:
            source = open_source(spec)
            first = _first_frame(source, spec)
    except SourceError as exc:
        raise HardwareError(f"{src_where}: {exc}") from None
    if first is not None and (first.shape[1], first.shape[0]) != (model.width, model.height):
        source.close()
        raise HardwareError(f"{src_where}: the camera gives {first.shape[1]}×{first.shape[0]} frames, "
                            f"but {cam.calibration} is for {model.width}×{model.height}")
    if first is not None:
        source = LatestFrame(source, latency_s=cam.latency_s, period_s=1.0 / cam.rate_hz,
                             expect_size=(model.width, model.height))
    ids = {a.robot_id: a.name for a in plant.agvs}
    try:
        localizer = Localizer(model, known_ids=set(ids))
    except ValueError as exc:
        source.close()
        raise HardwareError(f"{cal_where}: {exc}") from None
    # Both kinds of source stamp frames with their capture instant (arrival − latency), and
    # a frame is here when it is read: fixes are handed over as soon as they are localized.
    return VisionLoop(source, localizer, ids, latency_s=0.0)


def _first_frame(source, spec):
    deadline = time.monotonic() + CAMERA_OPEN_S
    while time.monotonic() < deadline:
        frame = source.read(time.monotonic())
        if frame is not None:
            return frame.image
        time.sleep(0.02)
    source.close()
    raise SourceError(f"camera source {spec!r}: opened, but no frame within {CAMERA_OPEN_S:g} s")


_MODELS = {1: "create1", 2: "create2"}


def _check_identity(plant: Plant, session: Session) -> None:
    """The robot behind each URI is the one the plant file names there (robot id and OI
    model from its INFO): swapped URIs would drive the wrong robot."""
    for i, spec in enumerate(plant.agvs):
        if spec.uri.startswith("vda5050://"):
            continue                    # a VDA 5050 vehicle (open_vehicles)
        info = session.client(spec.uri).info or {}
        rid, model = info.get("robot_id"), _MODELS.get(info.get("oi_model"), "?")
        if rid != spec.robot_id or model != spec.model:
            raise HardwareError(
                f"AGV {spec.name}: the robot at {spec.uri} is robot {rid} ({model}), but "
                f"{plant_line(plant, ('agvs', i, 'uri'))} names robot {spec.robot_id} "
                f"({spec.model}) there: swapped URIs? Nothing was moved.")


def _assert_safety_params(plant: Plant, session: Session) -> None:
    """Set the link watchdog to its default and the speed cap to the plant's limit on every
    robot, whatever an earlier session (or anyone) left there."""
    from ..protocol import PARAMS

    cap = max(PARAMS["SPEED_CAP_MM_S"].min, min(PARAMS["SPEED_CAP_MM_S"].max,
                                                round(plant.limits.speed_mm_s)))
    cmds = []
    for spec in plant.agvs:
        if spec.uri.startswith("vda5050://"):
            continue
        c = session.client(spec.uri)
        cmds += [c.set_param("WATCHDOG_MS", PARAMS["WATCHDOG_MS"].default),
                 c.set_param("SPEED_CAP_MM_S", cap)]
    for cmd in cmds:
        session.execute(cmd, timeout=5.0)


class _Inboxes:
    """One broker's messages, read once per tick and handed to each vehicle by serial."""

    def __init__(self, endpoint: MqttEndpoint) -> None:
        self.endpoint = endpoint
        self.boxes: dict[str, list] = {}

    def poll_for(self, serial: str) -> Callable[[], list]:
        self.boxes.setdefault(serial, [])

        def poll() -> list:
            for msg in self.endpoint.poll():
                parts = msg[0].split("/")
                if len(parts) == 5 and parts[3] in self.boxes:
                    self.boxes[parts[3]].append(msg)
            out, self.boxes[serial] = self.boxes[serial], []
            return out
        return poll


def open_vehicles(plant: Plant, *, on_command: Callable | None,
                  online_s: float = VEHICLE_ONLINE_S) -> tuple[list, dict]:
    """The plant's VDA 5050 vehicles (vda5050:// URIs): one MQTT endpoint per broker, and
    each vehicle online with a known position within `online_s`, or a located error."""
    links = {}
    for i, a in enumerate(plant.agvs):
        if a.uri.startswith("vda5050://"):
            try:
                links[i] = parse_uri(a.uri)
            except UriError as exc:
                raise HardwareError(f"{plant_line(plant, ('agvs', i, 'uri'))}: AGV {a.name}: {exc}") from None
    endpoints: dict[str, MqttEndpoint] = {}
    vehicles: dict[str, VdaAgv] = {}
    brokers_of: dict[str, str] = {}
    where = {a.name: plant_line(plant, ("agvs", i, "uri")) for i, a in enumerate(plant.agvs)}
    try:
        for i, link in links.items():
            spec = plant.agvs[i]
            if link.broker not in endpoints:
                ep = MqttEndpoint(parse_broker_uri(link.broker),
                                  f"pipeless-run-{os.getpid()}-{len(endpoints)}")
                ep.inboxes = _Inboxes(ep)
                endpoints[link.broker] = ep
            ep = endpoints[link.broker]
            edge = VehicleEdge(ep.publish, link.manufacturer, link.target, plant.name, wall=plant_epoch)
            ep.subscriptions += edge.subscriptions()
            vehicles[spec.name] = VdaAgv(spec.name, spec.robot_id, spec.model, edge,
                                         ep.inboxes.poll_for(link.target), on_command)
            vehicles[spec.name].docked_at = spec.start_docked
            brokers_of[spec.name] = link.broker
        for ep in endpoints.values():
            try:
                ep.start()
            except VdaError as exc:
                names = [n for n, b in brokers_of.items() if b == f"mqtt://{ep.broker.host}:{ep.broker.port}"]
                raise HardwareError(f"AGV {', '.join(names) or '?'}: {exc} — configured at "
                                    f"{', '.join(where[n] for n in names)}") from None
        deadline = time.monotonic() + online_s
        waiting = dict(vehicles)
        while waiting and time.monotonic() < deadline:
            for name, v in list(waiting.items()):
                v.ingest(time.monotonic())
                if v.ready:
                    del waiting[name]
            time.sleep(0.02)
        for name, v in waiting.items():
            raise HardwareError(f"AGV {name}: no VDA 5050 vehicle {v.edge.manufacturer}/{v.edge.serial} "
                                f"online with a known position on {brokers_of[name]} "
                                f"within {online_s:g} s (connection: {v.edge.connection}) — "
                                f"configured at {where[name]}")
    except BaseException:
        for ep in endpoints.values():
            ep.close()
        raise
    return list(endpoints.values()), vehicles


def open_agvs(plant: Plant, *, on_command: Callable | None, dt: float,
              handshake_s: float | None = None):
    """A wall-clock Session over every direct AGV's link, handshaken, and one AgvRuntime
    each (the VDA 5050 vehicles are open_vehicles')."""
    direct = [a for a in plant.agvs if not a.uri.startswith("vda5050://")]
    uris = [a.uri for a in direct]

    def located(exc: Exception) -> HardwareError:
        text = str(exc)
        for i, a in enumerate(plant.agvs):
            if a.uri in text or a.name in text:
                return HardwareError(f"AGV {a.name}: {text} — link configured at "
                                     f"{plant_line(plant, ('agvs', i, 'uri'))}")
        return HardwareError(f"{text} — links configured at {plant_line(plant, ('agvs',))}")

    try:
        session = Session(uris, plant=plant, dt=dt, allow_empty=True)
    except (LinkError, ValueError) as exc:
        raise located(exc) from None
    try:
        session.connect(timeout=handshake_s)
    except (AgvError, LinkError) as exc:
        session.close()
        raise located(exc) from None
    except BaseException:
        session.close()
        raise

    try:
        _check_identity(plant, session)
        _assert_safety_params(plant, session)
    except (AgvError, LinkError, HardwareError) as exc:
        session.close()
        raise exc if isinstance(exc, HardwareError) else located(exc) from None

    def cmd_hook(agv: str, name: str, fields: dict) -> None:
        if on_command is not None:
            on_command(agv, name, fields)

    agvs = {}
    for spec in direct:
        start = plant.start_pose(spec)
        rt = AgvRuntime(spec.name, spec.robot_id, spec.model, session.client(spec.uri),
                        plant.limits.speed_mm_s, plant.limits.accel_mm_s2, cmd_hook,
                        initial_pose=(start.x, start.y, start.theta))
        rt.docked_at = spec.start_docked
        agvs[spec.name] = rt
    return session, agvs
