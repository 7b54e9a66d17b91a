"""A master the project did not write (vda5050-sdk's MasterClient over aiomqtt) drives a
pipeless vehicle bridge on a simulated AGV: an order to the storage station with a
finePositioning (docking) action ends FINISHED, and the simulated robot's ground truth is
docked at the station."""

from __future__ import annotations

import asyncio
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

from vda5050 import Action, BlockingType, MasterClient, MasterConfig, OrderBuilder
from vda5050.model.enums import ConnectionState

from pipeless.model.plant import load_plant

SERIAL = "create-sdk-1"
TARGET = f"pipeless/{SERIAL}"
PIPELESS = str(Path(sys.executable).parent / "pipeless")


def start_bridge(broker_url: str, serial: str, agv: str = "sim://agv1", *extra: str):
    return subprocess.Popen([PIPELESS, "vda5050", "vehicle", agv,
                             "--broker", broker_url, "--serial", serial, "--json", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop_bridge(proc) -> dict:
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    return json.loads(out)


async def _drive(broker_url: str) -> dict:
    plant = load_plant()
    storage = plant.stations["storage"]
    start = plant.agv("agv1").start
    online = asyncio.Event()
    async with MasterClient(MasterConfig(broker_url=broker_url)) as mc:
        mc.on_connection(lambda c, key: online.set()
                         if c.connection_state == ConnectionState.ONLINE else None)
        await asyncio.wait_for(online.wait(), 20)
        order = (OrderBuilder(order_id="sdk-order-1", manufacturer="pipeless",
                              serial_number=SERIAL)
                 .add_node("start", x=start.x / 1000, y=start.y / 1000, theta=start.theta,
                           map_id=plant.name)
                 .add_edge("start", "storage-approach")
                 .add_node("storage-approach", x=storage.approach.x / 1000,
                           y=storage.approach.y / 1000, theta=storage.approach.theta,
                           map_id=plant.name,
                           actions=[Action(action_id="dock-storage",
                                           action_type="finePositioning",
                                           blocking_type=BlockingType.HARD,
                                           action_parameters=[{"key": "stationName",
                                                               "value": "storage"}])])
                 .build())
        await mc.dispatch(order, target=TARGET)
        done = await mc.wait_for_action(TARGET, "dock-storage", timeout=60)
        session = await mc.session(TARGET)
        statuses = {a.action_id: a.action_status.value for a in session.state.action_states}
        return {"done": done, "statuses": statuses,
                "last_node": session.state.last_node_id}


def test_sdk_master_docks_a_pipeless_vehicle(mosquitto, spy):
    proc = start_bridge(mosquitto.url, SERIAL)
    try:
        seen = asyncio.run(_drive(mosquitto.url))
    finally:
        summary = stop_bridge(proc)
    assert seen["done"], seen
    assert seen["statuses"]["dock-storage"] == "FINISHED", seen
    assert seen["last_node"] == "storage-approach"
    truth = summary["ground_truth"]
    docked = load_plant().stations["storage"].docked_pose
    assert truth["docked_at"] == "storage", truth
    assert math.hypot(truth["x_mm"] - docked.x, truth["y_mm"] - docked.y) < 40, truth
    # what the master saw went over the broker and conforms (the spy checks at teardown)
    assert spy.messages("order", SERIAL) and spy.messages("factsheet", SERIAL)
    states = spy.messages("state", SERIAL)
    assert any(a["actionId"] == "dock-storage" and a["actionStatus"] == "FINISHED"
               for s in states for a in s["actionStates"])


def test_pipeless_master_docks_along_the_roadmap(mosquitto, spy):
    """`pipeless vda5050 dock` routes around the plant to the mixer's lane and docks."""
    serial = "create-dock"
    proc = start_bridge(mosquitto.url, serial)
    try:
        r = subprocess.run([PIPELESS, "vda5050", "dock", serial, "mixer", "--broker",
                            mosquitto.url, "--json"], capture_output=True, text=True, timeout=150)
    finally:
        summary = stop_bridge(proc)
    assert r.returncode == 0, r.stderr + r.stdout
    out = json.loads(r.stdout)
    assert out["result"] == "FINISHED" and out["nodes"] >= 2
    assert summary["ground_truth"]["docked_at"] == "mixer", summary["ground_truth"]


def test_dock_of_a_vehicle_that_is_not_there_ends_within_its_timeout(mosquitto):
    """No vehicle under that serial: `vda5050 dock --timeout 2` says so after about 2 s (the
    online wait is bounded by the user's timeout, not its own 20 s), exit 3."""
    from click.testing import CliRunner

    from pipeless.cli import main

    t0 = time.monotonic()
    r = CliRunner(mix_stderr=False).invoke(main, ["vda5050", "dock", "nobody-here", "mixer", "--broker",
                                                  mosquitto.url, "--timeout", "2"])
    took = time.monotonic() - t0
    assert r.exit_code == 3 and "no vehicle online" in r.stderr and "within 2 s" in r.stderr, r.stderr
    assert took < 10, f"took {took:.1f} s with --timeout 2"
