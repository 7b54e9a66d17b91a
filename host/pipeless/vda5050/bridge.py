"""`pipeless vda5050 vehicle`: the vehicle bridge on one AGV URI, in a real-time loop.

One session (the AGV's client and, for sim:// URIs, a simulated plant holding just that
robot, paced to wall time because the master lives in wall time), one MQTT endpoint, one
VehicleBridge stepped every tick. The connection topic carries ONLINE (retained) while the
bridge runs, OFFLINE when it stops cleanly, and the broker publishes the retained last will
CONNECTIONBROKEN if the process dies.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from ..link import parse_uri
from ..model.clock import plant_epoch
from ..model.plant import Plant, load_plant
from .factsheet import factsheet
from .messages import VdaError, check_name, topic
from .mqtt import MqttEndpoint, parse_broker_uri
from .poses import BrokerPoses
from .tape_sweep import plant_tapes
from .vehicle import STATE_PERIOD_S, VehicleBridge

DEFAULT_MANUFACTURER = "pipeless"
CAMERA_RATE_HZ = 5.0


class SimCameraFixes:
    """The plant camera on the bridge's own simulated plant: the real renderer draws the
    robot's LED marker at its ground-truth pose and the real localizer finds it."""

    def __init__(self, sim, plant: Plant, name: str, robot_id: int, seed: int = 0) -> None:
        from ..vision import CameraModel, Localizer
        from ..vision.sources import open_source

        camera = CameraModel.default_sim()
        self.robot_id = robot_id
        self.source = open_source("sim", poses=lambda t: {robot_id: sim.ground_truth()[name]},
                                  plant=plant, camera=camera, rate_hz=CAMERA_RATE_HZ, seed=seed)
        self.localizer = Localizer(camera, known_ids={robot_id})
        self.latest: tuple[float, tuple[float, float, float]] | None = None
        self.frames = 0

    def step(self, now: float) -> None:
        frame = self.source.read(now)
        if frame is None:
            return
        self.frames += 1
        for d in self.localizer.locate(frame.image, frame.t):
            if d.robot_id == self.robot_id:
                self.latest = (frame.t, (d.x_mm, d.y_mm, d.heading_rad))


def _agv_spec(plant: Plant, uri: str):
    link = parse_uri(uri)
    if link.scheme == "sim":
        try:
            return plant.agv(link.target)
        except KeyError:
            raise VdaError(f"{uri}: no AGV named {link.target!r} in plant {plant.name!r} (it "
                           f"has {', '.join(a.name for a in plant.agvs)})") from None
    for a in plant.agvs:
        if a.uri == uri:
            return a
    return None


def run_vehicle(agv_uri: str, broker_uri: str, serial: str, *,
                manufacturer: str = DEFAULT_MANUFACTURER, plant: Plant | str | Path | None = None,
                seed: int = 0, firmware: str = "sil", duration: float | None = None,
                camera: str | None = "sim", poses: str | None = None,
                camera_name: str = "ceiling", robot_id: int | None = None,
                state_period: float = STATE_PERIOD_S,
                should_stop: Callable[[], bool] = lambda: False,
                on_ready: Callable[[dict[str, Any]], None] | None = None,
                wall: Callable[[], float] = plant_epoch) -> dict[str, Any]:
    """Bridge one AGV to a broker until `duration` s, should_stop() or Ctrl-C; returns the
    message counts and rates, order-to-motion latencies and, on sim://, the ground truth.

    camera "sim" (sim:// only): the simulated plant camera corrects the odometry before every
    leg step; None: odometry only. poses mqtt://HOST:PORT instead: the fixes of robot
    `robot_id` (default: the plant's id for this AGV) that a vision process publishes for
    camera `camera_name`; the AGV then depends on them and holds while they are stale."""
    from ..session import Session

    broker = parse_broker_uri(broker_uri)
    check_name("serial number", serial)
    check_name("manufacturer", manufacturer)
    if not isinstance(plant, Plant):
        plant = load_plant(None if plant is None else Path(plant))
    spec = _agv_spec(plant, agv_uri)
    link = parse_uri(agv_uri)
    camera, pose_broker = _pose_options(agv_uri, link, spec, camera, poses, robot_id)
    session = Session([agv_uri], plant=plant, seed=seed, firmware=firmware,
                      realtime=link.scheme == "sim")
    endpoint: MqttEndpoint | None = None
    vision: BrokerPoses | None = None
    try:
        session.connect()
        client = session.client()
        start = plant.start_pose(spec) if spec is not None and link.scheme == "sim" else None
        info = client.info or {}
        fw = (f"{info.get('fw_major')}.{info.get('fw_minor')}.{info.get('fw_patch')}"
              if info else None)
        model = spec.model if spec is not None else "create1"
        cam = (SimCameraFixes(session.sim, plant, link.target, spec.robot_id, seed)
               if camera == "sim" else None)
        if pose_broker is not None:
            vision = BrokerPoses(MqttEndpoint(pose_broker, f"pipeless-vehicle-{serial}-poses"), camera_name)
            vision.endpoint.start()
            fix = vision.source_for(robot_id if robot_id is not None else spec.robot_id, lambda: session.now)
        else:
            fix = None if cam is None else (lambda: cam.latest)
        bridge = VehicleBridge(
            client, lambda t, doc, qos, retain: endpoint.publish(t, doc, qos, retain),
            manufacturer=manufacturer, serial=serial, map_id=plant.name,
            factsheet=lambda: factsheet(bridge.headers, bridge.wall, model, plant.limits, fw,
                                        state_period),
            speed_mm_s=plant.limits.speed_mm_s, accel_mm_s2=plant.limits.accel_mm_s2,
            start_pose=None if start is None else (start.x, start.y, start.theta),
            state_period=state_period, fix=fix, fix_required=vision is not None,
            tapes=plant_tapes(plant))
        bridge.docked = bool(spec is not None and spec.start_docked and link.scheme == "sim")
        bridge.wall = wall()
        endpoint = MqttEndpoint(
            broker, f"pipeless-vehicle-{manufacturer}-{serial}",
            subscriptions=[topic(manufacturer, serial, "order"),
                           topic(manufacturer, serial, "instantActions")],
            will=(topic(manufacturer, serial, "connection"),
                  bridge.connection_message("CONNECTIONBROKEN"), True))
        endpoint.start()
        session.add_hook(_bridge_hook(bridge, endpoint, cam, vision, wall))
        t0 = session.now
        if on_ready is not None:
            on_ready({"serial": serial, "manufacturer": manufacturer, "agv": agv_uri,
                      "broker": str(broker)})
        while not should_stop() and (duration is None or session.now - t0 < duration):
            session.tick()
        out = _summary(session, bridge, endpoint, session.now - t0, link)
        out["camera"] = None if cam is None else {"frames": cam.frames,
                                                  "fixes_applied": bridge.fixes_applied}
        if vision is not None:
            out["poses"] = {"received": vision.received, "rejected": vision.rejected,
                            "fixes_applied": bridge.fixes_applied}
        return out
    finally:
        if vision is not None:
            vision.endpoint.close()
        if endpoint is not None:
            endpoint.close(final=(topic(manufacturer, serial, "connection"),
                                  {**bridge.connection_message("OFFLINE")}, True))
        session.close()


def _pose_options(agv_uri: str, link, spec, camera: str | None, poses: str | None,
                  robot_id: int | None):
    """The camera and pose-broker options checked together: (camera, pose broker or None);
    fixes from a broker replace the simulated camera."""
    if camera not in (None, "sim"):
        raise ValueError(f"--camera {camera}: the bridge knows only the simulated camera 'sim'")
    if camera == "sim" and link.scheme != "sim":
        raise ValueError(f"--camera sim: needs a sim:// AGV, not {agv_uri}")
    pose_broker = parse_broker_uri(poses) if poses is not None else None
    if pose_broker is not None:
        camera = None
        if robot_id is None and spec is None:
            raise ValueError(f"--poses: {agv_uri} is not in the plant file; give --robot-id")
    return camera, pose_broker


def _bridge_hook(bridge: VehicleBridge, endpoint: MqttEndpoint, cam: SimCameraFixes | None,
                 vision: BrokerPoses | None, wall: Callable[[], float]) -> Callable[[float], None]:
    """Every tick: the camera or the broker's fixes, the announcement after each (re)connect
    to the broker, then the bridge with the messages that arrived."""
    announced = [0]

    def hook(now: float) -> None:
        w = wall()
        bridge.wall = w
        if cam is not None:
            cam.step(now)
        if vision is not None:
            vision.step(now, w)
        if endpoint.connects != announced[0]:
            announced[0] = endpoint.connects
            bridge.announce()
        bridge.step(now, w, endpoint.poll())

    return hook


def _summary(session, bridge: VehicleBridge, endpoint: MqttEndpoint, elapsed: float,
             link) -> dict[str, Any]:
    rates = {k: round(v / elapsed, 3) if elapsed > 0 else None
             for k, v in bridge.counts.items() if k in ("state", "visualization")}
    lat = bridge.first_motion_after_order
    out: dict[str, Any] = {
        "serial": bridge.serial, "elapsed_s": round(elapsed, 3),
        "messages": dict(bridge.counts), "rates_per_s": rates,
        "mqtt": {"published": endpoint.published, "received": endpoint.received,
                 "inbox_dropped": endpoint.dropped, "connects": endpoint.connects},
        "order_to_command_ms": [round(v * 1000, 1) for v in lat],
        "order_to_moving_ms": [round(v * 1000, 1) for v in bridge.order_to_moving],
        "order_transit_ms": [round(v * 1000, 1) for v in bridge.order_transit],
        "last_node_id": bridge.last_node_id,
        "actions": {k: s.status for k, s in bridge.actions.items()},
        "errors": list(bridge.errors),
        "tape_backoffs": bridge.tape_backoffs,
    }
    if link.scheme == "sim":
        robot = session.sim.robots[link.target]
        p = robot.pose
        out["ground_truth"] = {"x_mm": round(p.x, 1), "y_mm": round(p.y, 1),
                               "theta_rad": round(p.theta, 4), "docked_at": robot.docked_at}
    return out
