"""AGVs named vda5050://SERIAL@HOST:PORT in a plant file: the run's set-up says what is wrong
with one (bad URI, no broker, no vehicle online) naming the AGV and its plant-file line, and
a planned leg becomes VDA 5050 nodes that hold where the plan holds.

Real sockets and a real broker (the private mosquitto of tests/host/vda5050), no vehicle."""

from __future__ import annotations

import math
import socket
from pathlib import Path

import pytest

from pipeless.control import TimedPath
from pipeless.execute.hardware import HardwareError, open_vehicles
from pipeless.execute.vda_agv import leg_nodes
from pipeless.model.plant import PlantError, load_plant
from pipeless.vda5050.broker import Mosquitto

REPO_ROOT = Path(__file__).resolve().parents[3]
DEFAULT = REPO_ROOT / "examples" / "plants" / "default.yaml"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _plant(tmp_path: Path, uri: str) -> tuple[Path, int]:
    """The default plant with agv2's link replaced by `uri`; returns (path, line of it)."""
    lines = DEFAULT.read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if "name: agv2" in ln)
    assert 'uri: "sim://agv2"' in lines[i]
    lines[i] = lines[i].replace('"sim://agv2"', f"'{uri}'")
    p = tmp_path / "vda.yaml"
    p.write_text("\n".join(lines) + "\n")
    return p, i + 1


@pytest.mark.parametrize("uri,says", [
    ("vda5050://127.0.0.1:1883", "SERIAL@HOST:PORT"),
    ("vda5050://c/2@127.0.0.1:1883", "letters, digits"),
])
def test_bad_vda5050_uri_is_located_when_the_plant_loads(tmp_path, uri, says):
    p, line = _plant(tmp_path, uri)
    with pytest.raises(PlantError) as ei:
        load_plant(p)
    msg = str(ei.value)
    assert f"{p}:{line}" in msg and says in msg, msg


def test_no_broker_names_agv_broker_and_line(tmp_path):
    port = _free_port()
    p, line = _plant(tmp_path, f"vda5050://c2@127.0.0.1:{port}")
    with pytest.raises(HardwareError) as ei:
        open_vehicles(load_plant(p), on_command=None)
    msg = str(ei.value)
    assert f"127.0.0.1:{port}" in msg and "agv2" in msg and f"{p}:{line}" in msg, msg


def test_no_vehicle_online_names_vehicle_broker_and_line(tmp_path):
    with Mosquitto(tmp_path, max_lifetime_s=60) as broker:
        p, line = _plant(tmp_path, f"vda5050://c2@127.0.0.1:{broker.port}?manufacturer=acme")
        with pytest.raises(HardwareError) as ei:
            open_vehicles(load_plant(p), on_command=None, online_s=1.0)
    msg = str(ei.value)
    assert "acme/c2" in msg and f"127.0.0.1:{broker.port}" in msg and f"{p}:{line}" in msg, msg
    assert "within 1 s" in msg


def _leg():
    # east 600 mm, a wait at (600, 0), then north 400 mm: waypoints every 100 mm
    samples = [(i * 0.5, 100.0 * i, 0.0, 0.0) for i in range(7)]
    samples += [(3.0 + 5.0, 600.0, 0.0, 0.0)]
    samples += [(8.0 + 0.5 * j, 600.0, 100.0 * j, math.pi / 2) for j in range(1, 5)]
    path = TimedPath(samples)
    return path, [t for t, *_ in samples]


def test_a_leg_is_straight_edges_with_its_holds_kept():
    path, wt = _leg()
    nodes, node_of = leg_nodes("a", path, wt)
    # straight runs are one edge each: start, the corner (where it also waits), the end
    assert [(round(n.x_mm), round(n.y_mm)) for n in nodes] == [(0, 0), (600, 0), (600, 400)]
    assert nodes[-1].theta == pytest.approx(math.pi / 2)
    assert node_of[0] == 0 and node_of[6] == node_of[7] == 1 and node_of[-1] == 2
    # a waypoint where the plan may hold (or that another AGV waits for) keeps its node
    nodes, node_of = leg_nodes("a", path, wt, fixed={3, 10})
    assert (round(nodes[node_of[3]].x_mm), round(nodes[node_of[3]].y_mm)) == (300, 0)
    assert (round(nodes[node_of[10]].x_mm), round(nodes[node_of[10]].y_mm)) == (600, 300)
    # every other waypoint maps to a node at or after it along the leg
    assert node_of == sorted(node_of)
