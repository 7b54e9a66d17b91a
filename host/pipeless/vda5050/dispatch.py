"""`pipeless vda5050 dock`: send one vehicle to a station and dock it, as a master does.

The route comes from the plant's roadmap (around obstacles, outside every dock lane) from
where the vehicle reports itself to the lane's mouth, a straight run before the approach
pose along the lane axis; the last node is the approach pose with a finePositioning action.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

from ..model.create import MAX_DOCK_ATTEMPTS
from ..model.plant import Plant, load_plant
from ..planning.roadmap import NoPath, Roadmap
from .messages import BrokerUnreachable, VdaError, check_name
from .master import VehicleEdge, Waypoint
from .mqtt import MqttEndpoint, parse_broker_uri
from .vehicle import LANE_ENTRY_MM

ONLINE_TIMEOUT_S = 20.0


def _dock_node(plant: Plant, station: str, attempt: int) -> Waypoint:
    st = plant.stations[station]
    return Waypoint(station, st.approach.x, st.approach.y, st.approach.theta, (
        {"actionId": f"dock-{station}-{attempt}", "actionType": "finePositioning",
         "blockingType": "HARD", "actionParameters": [{"key": "stationName", "value": station}]},))


def dock_route(plant: Plant, station: str, pose: tuple[float, float, float]) -> list[Waypoint]:
    st = plant.stations[station]
    mouth = st.approach.offset(-LANE_ENTRY_MM)
    try:
        path = Roadmap(plant).path((pose[0], pose[1]), (mouth.x, mouth.y))
    except NoPath:
        raise VdaError(f"no path on plant {plant.name!r} from ({pose[0]:.0f}, {pose[1]:.0f}) "
                       f"to the mouth of {station}'s lane") from None
    nodes = [Waypoint("start", pose[0], pose[1])]
    nodes += [Waypoint(f"{station}-via{i}", x, y) for i, (x, y) in enumerate(path[1:], 1)]
    nodes.append(_dock_node(plant, station, 1))
    return nodes


def dock_vehicle(broker_uri: str, serial: str, station: str, *, manufacturer: str = "pipeless",
                 plant: Plant | str | Path | None = None, timeout: float = 120.0,
                 progress: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Drive the vehicle to `station` and dock; returns the outcome (FINISHED or FAILED)."""
    broker = parse_broker_uri(broker_uri)
    check_name("serial number", serial)
    if not isinstance(plant, Plant):
        plant = load_plant(None if plant is None else Path(plant))
    if station not in plant.stations:
        raise VdaError(f"no station {station!r} in plant {plant.name!r} (it has "
                       f"{', '.join(plant.stations)})")
    endpoint = MqttEndpoint(broker, f"pipeless-master-{serial}")
    edge = VehicleEdge(endpoint.publish, manufacturer, serial, plant.name, wall=time.time)
    endpoint.subscriptions = edge.subscriptions()
    endpoint.start()
    try:
        def run(pred: Callable[[], bool], limit: float) -> bool:
            t0 = time.monotonic()
            while time.monotonic() - t0 < limit:
                edge.step(time.monotonic(), endpoint.poll())
                if pred():
                    return True
                time.sleep(0.01)
            return False

        online_s = min(ONLINE_TIMEOUT_S, timeout)   # the user's --timeout bounds this wait too
        if not run(lambda: edge.ready and edge.pose is not None, online_s):
            last = f" (its last connection message: {edge.connection})" if edge.connection != "UNKNOWN" else ""
            raise BrokerUnreachable(f"{manufacturer}/{serial}: no vehicle online with a known "
                                    f"position on {broker} within {online_s:g} s{last}")
        route = dock_route(plant, station, edge.pose)
        progress(f"{serial}: {len(route)} nodes to {station}")
        t0 = time.monotonic()
        edge.drive(route, released=len(route))
        for attempt in range(1, MAX_DOCK_ATTEMPTS + 1):
            action = edge.route[-1].actions[0]["actionId"]
            left = timeout - (time.monotonic() - t0)
            ended = run(lambda: edge.action_status(action) in ("FINISHED", "FAILED")
                        or not edge.online, left)
            status = edge.action_status(action) if ended else "TIMEOUT"
            if status != "FAILED" or attempt == MAX_DOCK_ATTEMPTS or not edge.ready:
                break
            # The vehicle backs out of the lane and comes straight in again.
            progress(f"{serial}: dock attempt {attempt} failed, again")
            edge.drive([Waypoint(f"retry{attempt}", *edge.pose[:2]),
                        _dock_node(plant, station, attempt + 1)], released=2)
        return {"serial": serial, "station": station, "result": status,
                "connection": edge.connection, "duration_s": round(time.monotonic() - t0, 2),
                "nodes": len(route), "attempts": attempt, "pose": edge.pose, "errors": edge.errors,
                "resends": edge.counts["resends"], "states_lost": edge.counts["states_lost"]}
    finally:
        endpoint.close()
