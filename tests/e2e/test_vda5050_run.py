"""`pipeless run` as a VDA 5050 master across processes on one private broker: the simulated
world (`pipeless sim serve`: its AGVs behind TCP serial links, its ceiling camera as an
MJPEG stream), a vision process publishing poses (`pipeless locate --publish`), a vehicle
bridge per VDA 5050 AGV (`pipeless vda5050 vehicle`), and the master (`pipeless run
small.yaml` on a plant file naming those AGVs `vda5050://SERIAL@HOST:PORT`). In the mixed
fleet, two AGVs are the master's own over their serial links, seen by its own camera.
Ground truth comes from the world's motion-capture file; the bars are a direct run's.

Here the world runs in real time (the master, bridges and camera live on the wall clock), so
one run takes as long as the recipe: ~630 s of makespan, about 12 minutes with its set-up.
These tests are `make test-vda5050-run`, not part of `make test` (whose time budget they
exceed). `test_small_recipe_on_a_time_scaled_world` is the same check on a world running up
to TIME_SCALE times faster (every process on the world's clock file): ~5-6 minutes on a
loaded 2-core machine (the world slows down to what it can keep up with), ~2½ estimated on
an idle one.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pipeless.model.create import HANDOVER_HEADING_TOL_DEG, HANDOVER_POS_TOL_MM
from pipeless.model.plant import load_plant
from pipeless.vda5050.broker import Mosquitto

REPO_ROOT = Path(__file__).resolve().parents[2]
PIPELESS = str(Path(sys.executable).parent / "pipeless")
RUN_LIMIT_S = 1500   # wall seconds; a scaled world runs at 1× while the machine cannot keep up
# The master's overrun guard, in plant time: on a time-scaled world a stall of the loop lets
# the AGVs drive K times as far, so the default 100 ms would be 100/K ms of the wall clock,
# which a machine shared by the other processes of this run (and a test suite) exceeds. The
# guard itself is held to its 100 ms by its own tests; here it is set above a host's stall.
OVERRUN_MS = 2000


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _plants(tmp: Path, broker_port: int, direct: set[str]):
    """The world's plant (serial links, an MJPEG camera) and the master's (vda5050 URIs for
    every AGV not in `direct`)."""
    doc = yaml.safe_load((REPO_ROOT / "examples" / "plants" / "default.yaml").read_text())
    links = {}
    for agv in doc["agvs"]:
        agv["uri"] = links[agv["name"]] = f"serial://socket://127.0.0.1:{_port()}"
    stream = f"http://127.0.0.1:{_port()}/stream.mjpg"
    doc["camera"] = {"source": stream,
                     "calibration": str(REPO_ROOT / "calibration" / "sim-camera.yaml"),
                     "latency_s": 0.08, "rate_hz": 5}
    world = tmp / "world.yaml"
    world.write_text(yaml.safe_dump(doc, sort_keys=False))
    bridged = {}
    for agv in doc["agvs"]:
        if agv["name"] not in direct:
            bridged[agv["name"]] = links[agv["name"]]
            agv["uri"] = f"vda5050://c{agv['name'][-1]}@127.0.0.1:{broker_port}"
    master = tmp / "master.yaml"
    master.write_text(yaml.safe_dump(doc, sort_keys=False))
    return world, master, stream, bridged


def _spawn(*args: str, out=subprocess.DEVNULL, log: Path | None = None) -> subprocess.Popen:
    err = log.open("w") if log is not None else subprocess.DEVNULL
    # A bug shows its traceback in the process's log (the assertion prints the log's end).
    env = {**os.environ, "PIPELESS_TRACEBACK": "1"}
    return subprocess.Popen([PIPELESS, *args], stdout=out, stderr=err, text=True, cwd=REPO_ROOT,
                            env=env)


def _stop(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


@pytest.mark.parametrize("direct", [set(), {"agv2", "agv3"}], ids=["vda5050", "mixed"])
def test_small_recipe_through_vehicle_bridges(direct, tmp_path, load_test_module):
    check_fleet(direct, tmp_path, load_test_module)


TIME_SCALE = 5.0


def test_small_recipe_on_a_time_scaled_world(tmp_path, load_test_module):
    figures = check_fleet(set(), tmp_path, load_test_module, scale=TIME_SCALE)
    assert figures["world_clock"] is not None and figures["world_clock"]["max_rate"] == TIME_SCALE


def check_fleet(direct: set[str], tmp_path: Path, load_test_module, scale: float = 1.0) -> dict:
    """small.yaml through the bridges (the AGVs in `direct` the master's own), held to a direct
    run's bars; the world up to `scale` times faster than the wall clock. Returns the figures."""
    (tmp_path / "mosquitto").mkdir()
    with Mosquitto(tmp_path / "mosquitto", max_lifetime_s=RUN_LIMIT_S + 300) as broker:
        # The VDA 5050 suite's spy: every message validated against the official schemas.
        spy = load_test_module("tests/host/vda5050/conftest.py", "vda5050_conformance").ConformanceSpy(broker.port)
        try:
            result, records, truth, world = _run(tmp_path, broker, direct, scale)
            figures = truth_figures(records, truth, load_plant(tmp_path / "master.yaml"))
            serials = sorted({m["serialNumber"] for m in spy.messages("state")})
            # per second of plant time (the journal's time line; wall_s is the wall clock's)
            plant_s = max(r["t"] for r in records)
            rates = {s: {sub: round(len(spy.messages(sub, s)) / plant_s, 2)
                         for sub in ("order", "instantActions", "state", "visualization")}
                     for s in serials}
            orders = spy.messages("order")
        finally:
            spy.close()
        assert not spy.bad, "non-conforming VDA 5050 messages:\n" + "\n".join(spy.bad[:20])
    figures = {"fleet": "mixed" if direct else "vda5050", "makespan_s": result["makespan_s"],
               "planned_makespan_s": result["planned_makespan_s"], "wall_s": result["wall_s"],
               "plant_s": round(plant_s, 1),
               **figures, "messages_per_s": rates, "world_clock": world.get("clock")}
    print(json.dumps(figures))
    assert result["status"] == "completed", result
    assert result["layers_done"] == result["layers_total"] == 2
    # the same bars as a direct run, against the world's ground truth
    plant = load_plant(tmp_path / "master.yaml")
    assert figures["collisions"] == 0, figures
    assert figures["min_separation_mm"] > plant.limits.footprint_mm, figures
    assert figures["handovers"] >= 6, figures
    assert figures["worst_handover_mm"] <= HANDOVER_POS_TOL_MM, figures
    assert figures["worst_handover_deg"] <= HANDOVER_HEADING_TOL_DEG, figures
    bridged = {f"c{a.name[-1]}" for a in plant.agvs if a.uri.startswith("vda5050://")}
    assert orders and {o["serialNumber"] for o in orders} <= bridged
    if direct:
        # the direct AGVs drove (their park legs), the bridged ones took the work
        moved = {r["agv"] for r in records if r["type"] == "task_end"}
        assert direct <= moved, moved
    return figures


def _run(tmp: Path, broker, direct: set[str], scale: float = 1.0):
    """Every process of the plant started, the master's run to its end, every process
    stopped (also when anything fails)."""
    world_plant, master_plant, stream, bridged = _plants(tmp, broker.port, direct)
    truth = tmp / "truth.jsonl"
    clock = tmp / "world.clock"
    k = ("--clock", str(clock)) if scale != 1.0 else ()
    world = _spawn("sim", "serve", "--plant", str(world_plant), "--truth", str(truth), "--json",
                   *(("--time-scale", f"{scale:g}") + k if k else ()),
                   out=subprocess.PIPE, log=tmp / "world.log")
    procs = [world]
    try:
        assert world.stdout.readline().strip() == "ready", (tmp / "world.log").read_text()[-2000:]
        procs.append(_spawn("locate", stream, "--camera",
                            str(REPO_ROOT / "calibration" / "sim-camera.yaml"),
                            "--publish", broker.url, *k, log=tmp / "vision.log"))
        for name, uri in bridged.items():
            procs.append(_spawn("vda5050", "vehicle", uri, "--plant", str(world_plant),
                                "--broker", broker.url, "--serial", f"c{name[-1]}",
                                "--poses", broker.url, *k, log=tmp / f"bridge-{name}.log"))
        journal = tmp / "journal.jsonl"
        master = _spawn("run", str(REPO_ROOT / "examples" / "recipes" / "small.yaml"),
                        "--plant", str(master_plant), "--journal", str(journal), "--json", *k,
                        *(("--overrun-ms", f"{OVERRUN_MS:g}") if k else ()),
                        out=subprocess.PIPE, log=tmp / "master.log")
        procs.append(master)
        try:
            out, _ = master.communicate(timeout=RUN_LIMIT_S)
        except subprocess.TimeoutExpired:
            master.kill()
            out, _ = master.communicate()
        err = (tmp / "master.log").read_text()[-3000:]
        assert master.returncode == 0, (master.returncode, err, out[-2000:])
        result = json.loads(out)
    finally:
        _stop(*reversed(procs))
    records = [json.loads(line) for line in journal.read_text().splitlines()]
    summary = world.stdout.read()
    return result, records, truth, json.loads(summary) if summary.strip() else {}


def truth_figures(records: list[dict], truth: Path, plant) -> dict:
    """Hand-overs and separation from the world's motion capture: each journaled hand-over
    against the true pose the AGV stood at then, and the smallest distance between two AGVs."""
    wall0 = next(r for r in records if r["type"] == "hardware")["wall_epoch"]
    frames = [json.loads(line) for line in truth.read_text().splitlines()]
    walls = [f["wall"] for f in frames]

    def at(wall: float) -> dict:
        i = min(range(len(walls)), key=lambda k: abs(walls[k] - wall))
        return frames[i]["poses"]

    def standing_before(wall: float, agv: str, ap) -> tuple[float, float, float]:
        """The true pose the AGV stood at, near the approach, when the journaled hand-over
        was taken: the last motion-capture frame before it with its wheels at rest (the
        master journals a vehicle's hand-over when its state arrives, which on a loaded
        machine may be after the firmware's docking has set off into the lane)."""
        i = min(range(len(walls)), key=lambda k: abs(walls[k] - wall))
        for f in reversed(frames[max(0, i - 300):i + 1]):
            x, y, th = f["poses"][agv]
            if f["wheels"][agv] == [0.0, 0.0] and f["commanded"][agv] == [0.0, 0.0] \
                    and math.hypot(x - ap.x, y - ap.y) < 300.0:
                return x, y, th
        return at(wall)[agv]

    errors = []
    for h in (r for r in records if r["type"] == "handover"):
        ap = plant.stations[h["station"]].approach
        x, y, th = standing_before(wall0 + h["t"], h["agv"], ap)
        dth = (th - ap.theta + math.pi) % (2 * math.pi) - math.pi
        errors.append((math.hypot(x - ap.x, y - ap.y), abs(math.degrees(dth))))
    min_sep, contacts = math.inf, 0
    for f in frames:
        p = list(f["poses"].values())
        for i in range(len(p)):
            for j in range(i + 1, len(p)):
                d = math.hypot(p[i][0] - p[j][0], p[i][1] - p[j][1])
                min_sep = min(min_sep, d)
                contacts += d < plant.limits.footprint_mm
    return {"handovers": len(errors),
            "handover_mm": [round(e[0], 1) for e in errors],
            "handover_deg": [round(e[1], 2) for e in errors],
            "worst_handover_mm": round(max((e[0] for e in errors), default=0.0), 1),
            "worst_handover_deg": round(max((e[1] for e in errors), default=0.0), 2),
            "min_separation_mm": round(min_sep), "collisions": contacts}
