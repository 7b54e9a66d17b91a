"""`pipeless stop --plant PLANT` reaches a VDA 5050 vehicle without a run: cancelOrder over
its broker stops it half-way along an order (its bridge's own ground truth says so), and a
vehicle that is not online is an unreachable AGV (exit 3) naming the plant-file line."""

from __future__ import annotations

import json
import subprocess
import time

import yaml

from pipeless.model.plant import load_plant

from .conftest import PIPELESS
from .test_vehicle_protocol import START, Master

SERIAL = "create-stop"


def _plant(tmp_path, port: int):
    doc = yaml.safe_load(load_plant().source.read_text())
    doc["agvs"] = [dict(doc["agvs"][0], uri=f"vda5050://{SERIAL}@127.0.0.1:{port}")]
    path = tmp_path / "vda-plant.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _stop(plant):
    return subprocess.run([PIPELESS, "stop", "--plant", str(plant), "--json", "--timeout", "10"],
                          capture_output=True, text=True, timeout=60)


def test_stop_cancels_a_driving_vehicle_and_names_an_offline_one(mosquitto, spy, sim_bridge,
                                                                 tmp_path):
    plant = _plant(tmp_path, mosquitto.port)
    proc = sim_bridge(SERIAL)
    m = Master(mosquitto.port, SERIAL)
    try:
        m.wait(lambda s: s.get("agvPosition", {}).get("positionInitialized"), 30, "pose set")
        x0, y0 = START.x, START.y
        # ~2.3 m with two turns: longer than `pipeless stop` takes to start under load
        m.order("long", 0, [("s", x0, y0, None, []), ("a", x0 + 700, y0, None, []),
                            ("b", x0 + 700, y0 + 900, None, []), ("far", x0, y0 + 900, None, [])])
        m.wait(lambda s: s["orderId"] == "long" and s["driving"], 10, "driving")
        r = _stop(plant)
        assert r.returncode == 0, r.stderr + r.stdout
        out = json.loads(r.stdout)
        assert out["via"] == "links" and out["agvs"][0]["stopped"], out
        st = m.wait(lambda s: not s["driving"], 5, "standing")
        assert st["lastNodeId"] != "far" and not st["nodeStates"], st
        time.sleep(1.0)                     # the Create brakes ~0.4 s after its wheels are told 0
        here = m.state()["agvPosition"]
        time.sleep(1.5)
        now = m.state()["agvPosition"]                               # and it stays there
        assert abs(now["x"] - here["x"]) < 0.005 and abs(now["y"] - here["y"]) < 0.005
        assert m.state()["lastNodeId"] != "far"
    finally:
        m.close()
        proc.terminate()
        proc.wait(20)
    r = _stop(plant)
    assert r.returncode == 3, r.stderr + r.stdout
    out = json.loads(r.stdout)
    assert not out["agvs"][0]["stopped"] and "vda-plant.yaml:" in out["agvs"][0]["error"], out
