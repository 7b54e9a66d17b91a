"""`pipeless stop` for a VDA 5050 vehicle (a `vda5050://SERIAL@HOST:PORT` plant-file URI)
when no run holds it: the instant action cancelOrder over its broker, and its state until it
says it stands still.

cancelOrder, not startPause: the bridge stops the wheels at once either way, but a paused
vehicle would stay paused for the next run's orders; a cancelled one takes them. A vehicle
with no order answers the cancel with noOrderToCancel and is stopped if its state says it
is not driving.
"""

from __future__ import annotations

import os
import time
from typing import Any

from ..link import parse_uri
from .master import VehicleEdge
from .messages import BrokerUnreachable
from .mqtt import MqttEndpoint, parse_broker_uri


class VehicleNotStopped(RuntimeError):
    """The vehicle is online but its state did not show it standing within the timeout."""


def stop_vehicle(uri: str, timeout: float = 5.0) -> dict[str, Any]:
    """cancelOrder to the vehicle at `uri`; returns its serial, the time to a state that
    shows it standing (rtt_s) and that state's orderId and lastNodeId. BrokerUnreachable:
    no broker, or no vehicle online on it; VehicleNotStopped: online, but still driving."""
    link = parse_uri(uri)
    endpoint = MqttEndpoint(parse_broker_uri(link.broker), f"pipeless-stop-{os.getpid()}-{link.target}")
    edge = VehicleEdge(endpoint.publish, link.manufacturer, link.target, "", wall=time.time)
    endpoint.subscriptions = edge.subscriptions()
    endpoint.start()
    try:
        deadline = time.monotonic() + timeout

        def wait(pred) -> bool:
            while time.monotonic() < deadline:
                edge.step(time.monotonic(), endpoint.poll())
                if pred():
                    return True
                time.sleep(0.01)
            return False

        # its retained connection topic, then (online) its next state
        if not wait(lambda: edge.connection != "UNKNOWN" and (edge.state is not None
                                                              or not edge.online)) \
                or not edge.online:
            raise BrokerUnreachable(f"{link.manufacturer}/{link.target}: no vehicle online on "
                                    f"{link.broker} (connection: {edge.connection})")
        t0 = time.monotonic()
        action = edge.instant("cancelOrder")

        def standing() -> bool:
            s = edge.state or {}
            status = edge.action_status(action)
            return status in ("FINISHED", "FAILED") and not s.get("driving")

        if not wait(standing):
            raise VehicleNotStopped(f"{link.manufacturer}/{link.target}: cancelOrder sent, but its "
                                    f"state still says driving after {timeout:g} s")
        s = edge.state or {}
        return {"serial": link.target, "rtt_s": round(time.monotonic() - t0, 3),
                "order_id": s.get("orderId"), "last_node_id": s.get("lastNodeId"),
                "cancel": edge.action_status(action)}
    finally:
        endpoint.close()
