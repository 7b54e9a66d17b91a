"""The run's view of a VDA 5050 vehicle (execute/vda_agv.py) against a real bridge process:
a leg released in part and then in full, the bridge SIGKILLed half-way (its retained last
will: the vehicle is not ready, nothing is sent to it), and after the restart the rest of
the leg sent again from where it stands, with the executor's node indices unchanged."""

from __future__ import annotations

import signal
import time

from pipeless.execute.vda_agv import VdaAgv
from pipeless.model.plant import load_plant
from pipeless.vda5050 import MqttEndpoint, parse_broker_uri
from pipeless.vda5050.master import VehicleEdge, Waypoint

PLANT = load_plant()
START = PLANT.agv("agv1").start


def until(agv: VdaAgv, pred, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        agv.ingest(time.monotonic())
        if pred():
            return
        time.sleep(0.01)
    raise AssertionError(f"{what} within {timeout} s; state {agv.edge.state}")


def test_leg_released_in_part_survives_a_killed_bridge(mosquitto, spy, sim_bridge):
    serial = "create-run"
    proc = sim_bridge(serial)
    endpoint = MqttEndpoint(parse_broker_uri(mosquitto.url), "test-run-master")
    edge = VehicleEdge(endpoint.publish, "pipeless", serial, PLANT.name, wall=time.time)
    endpoint.subscriptions = edge.subscriptions()
    endpoint.start()
    sent: list[tuple[str, dict]] = []
    agv = VdaAgv("agv1", 1, "create1", edge, endpoint.poll,
                 on_command=lambda name, what, fields: sent.append((what, fields)))
    try:
        until(agv, lambda: agv.ready, 20, "vehicle ready")
        x0, y0 = START.x, START.y
        nodes = [Waypoint(f"w{i}", x0 + 300.0 * i, y0) for i in range(4)]
        agv.start_leg(nodes, 2)                      # the plan holds it at w1 for now
        until(agv, lambda: agv.node_reached == 1 and agv.wheels_idle, 30, "held at w1")
        time.sleep(1.0)
        agv.ingest(time.monotonic())
        assert agv.node_reached == 1 and not agv.leg_done
        agv.release(4)
        until(agv, lambda: agv.node_reached >= 2, 30, "w2 passed")

        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        until(agv, lambda: not agv.ready, 5, "killed bridge noticed")
        assert agv.edge.connection == "CONNECTIONBROKEN" and not agv.client.connected
        orders = len(spy.messages("order", serial))
        time.sleep(1.5)
        agv.ingest(time.monotonic())
        assert len(spy.messages("order", serial)) == orders, "an order went to a dead vehicle"

        proc = sim_bridge(serial)
        until(agv, lambda: agv.ready and agv.order_lost, 30, "back, without our order")
        reached = agv.node_reached
        before = len(spy.messages("order", serial))
        agv.resume_leg()
        until(agv, lambda: len(spy.messages("order", serial)) > before, 5, "resumed order")
        doc = spy.messages("order", serial)[-1]
        assert [n["nodeId"] for n in doc["nodes"]][1:] == [n.node_id for n in nodes[reached + 1:]]
        assert all(n["released"] for n in doc["nodes"])
        until(agv, lambda: agv.leg_done, 40, "the rest of the leg driven")
        assert agv.node_reached == 3
        x, y, _ = agv.pose(time.monotonic())
        assert abs(x - nodes[-1].x_mm) < 40 and abs(y - nodes[-1].y_mm) < 40
        assert [w for w, _ in sent].count("ORDER") == 2 and ("ORDER_UPDATE" in [w for w, _ in sent])
    finally:
        endpoint.close()
