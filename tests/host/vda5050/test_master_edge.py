"""The master-side edge against a real vehicle bridge process: base released node by node,
a lost order re-sent (idempotently), missing state noticed, a killed bridge seen at once,
and the same vehicle taken up again after it restarts."""

from __future__ import annotations

import math
import signal
import time

from pipeless.model.plant import load_plant
from pipeless.vda5050 import MqttEndpoint, parse_broker_uri
from pipeless.vda5050.master import VehicleEdge, Waypoint

PLANT = load_plant()
START = PLANT.agv("agv1").start


class Lossy:
    """The master's publish with a fault: the next `drop` orders never reach the broker."""

    def __init__(self, endpoint: MqttEndpoint) -> None:
        self.endpoint, self.drop, self.dropped = endpoint, 0, 0

    def __call__(self, t: str, doc: dict, qos: int, retain: bool) -> None:
        if t.endswith("/order") and self.drop:
            self.drop -= 1
            self.dropped += 1
            return
        self.endpoint.publish(t, doc, qos, retain)


def run_until(edge: VehicleEdge, endpoint: MqttEndpoint, pred, timeout: float, what: str):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        edge.step(time.monotonic(), endpoint.poll())
        if pred():
            return time.monotonic() - t0
        time.sleep(0.01)
    raise AssertionError(f"{what} within {timeout} s; state {edge.state}")


def test_master_edge_release_resend_stale_and_restart(mosquitto, spy, sim_bridge):
    serial = "create-edge"
    proc = sim_bridge(serial)
    endpoint = MqttEndpoint(parse_broker_uri(mosquitto.url), "test-master")
    lossy = Lossy(endpoint)
    edge = VehicleEdge(lossy, "pipeless", serial, PLANT.name, wall=time.time)
    endpoint.subscriptions = edge.subscriptions()
    endpoint.start()
    try:
        run_until(edge, endpoint, lambda: edge.ready and edge.pose is not None, 20, "ready")
        x0, y0 = START.x, START.y
        route = [Waypoint("w0", x0, y0), Waypoint("w1", x0 + 250, y0),
                 Waypoint("w2", x0 + 250, y0 + 250), Waypoint("w3", x0, y0 + 250)]

        # the first order is lost on the way: the edge re-sends it, the vehicle drives once
        lossy.drop = 1
        edge.drive(route, released=2)
        run_until(edge, endpoint, lambda: edge.reached == 1 and not edge.state["driving"], 20,
                  "w1 reached after a re-send")
        assert lossy.dropped == 1 and edge.counts["resends"] >= 1
        time.sleep(1.2)                                   # the horizon is not driven
        edge.step(time.monotonic(), endpoint.poll())
        assert edge.reached == 1

        # an update lost too: re-sent; then the vehicle drives the newly released nodes
        lossy.drop = 1
        edge.release(4)
        run_until(edge, endpoint, lambda: edge.reached == 3 and not edge.state["driving"], 30,
                  "w3 reached after the update's re-send")
        assert lossy.dropped == 2
        x, y, _ = edge.pose
        assert math.hypot(x - route[3].x_mm, y - route[3].y_mm) < 40

        # no state for longer than the timeout (the bridge process is frozen): stale.
        # Measured from the last state that arrived, and counted from here on, so that a
        # loaded machine delaying the bridge earlier cannot change what is checked.
        episodes, requests = edge.counts["stale_episodes"], edge.counts["state_requests"]
        proc.send_signal(signal.SIGSTOP)
        run_until(edge, endpoint, lambda: not edge.ready, 10, "stale state noticed")
        silent = edge.now - edge.state_at
        assert edge.state_timeout_s < silent < edge.state_timeout_s + 1.5
        proc.send_signal(signal.SIGCONT)
        run_until(edge, endpoint, lambda: edge.ready, 10, "fresh state again")
        assert edge.counts["state_requests"] > requests
        assert edge.counts["stale_episodes"] == episodes + 1

        # killed: the retained last will says so at once
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        run_until(edge, endpoint, lambda: edge.connection == "CONNECTIONBROKEN", 5, "broken")
        assert not edge.ready
        # restarted: the vehicle is back, takes a new order from where it stands
        proc = sim_bridge(serial)
        run_until(edge, endpoint, lambda: edge.ready and edge.pose is not None, 20, "back")
        edge.drive([Waypoint("v0", x0, y0), Waypoint("v1", x0 + 200, y0)], released=2)
        run_until(edge, endpoint, lambda: edge.reached == 1 and not edge.state["driving"], 20,
                  "order after the restart")
    finally:
        endpoint.close()
