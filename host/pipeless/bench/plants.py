"""Random but valid plants for `pipeless bench plan --plants random`: plans must hold on
layouts nobody tuned them for.

A drawn plant has the default plant's structure and limits — storage, a mixer, one or two
filling stations, zero to two chargers, every dock lane running into a floor edge the way
the lab's stations stand — on a floor of 2.4–4.4 m a side, with zero to three rectangular
obstacles between the stations and one to four AGVs (robot ids 1–4: the camera's markers),
each with a start pose, most with a park pose, one perhaps a spare on a charger. Every draw
is checked by the same loader `pipeless plan` uses (planning.reach.load_plant: the model's
checks and reachability); one it rejects is drawn again, so a benchmark instance is always a
plant a lab could write. `plant_yaml` writes it out as a plant file.
"""

from __future__ import annotations

import math
import random
import tempfile
from pathlib import Path

import yaml

from ..model.plant import CREATE_RADIUS_MM, Plant, PlantError
from ..planning.reach import load_plant

LANE_MM = 450.0
SEP_MM = 330.0 + 130.0  # footprint + safety margin of the default limits
DRAWS = 200  # attempts at one valid plant before giving up (never reached in practice)

_TIMES = {
    "storage": {"pickup": 8, "pickup_docked": 4, "dropoff": 8},
    "mixing": {"lower": 4, "dose": 6, "mix": 20, "raise": 4},
    "filling": {"per_100ml": 10, "settle": 2},
}


def _wall_pose(rng: random.Random, floor, wall: str, clear: float) -> tuple[list[float], tuple]:
    """An approach pose whose lane runs into `wall`, `clear` mm of free floor between the
    lane's end stop and the wall; and the lane's box (for keeping things out of it)."""
    x0, x1, y0, y1 = floor
    depth = LANE_MM + CREATE_RADIUS_MM + clear  # approach pose to wall
    margin = 500.0
    if wall in ("west", "east"):
        y = rng.uniform(y0 + margin, y1 - margin)
        x = x0 + depth if wall == "west" else x1 - depth
        heading = 180.0 if wall == "west" else 0.0
    else:
        x = rng.uniform(x0 + margin, x1 - margin)
        y = y0 + depth if wall == "south" else y1 - depth
        heading = -90.0 if wall == "south" else 90.0
    th = math.radians(heading)
    ex, ey = x + (LANE_MM + CREATE_RADIUS_MM) * math.cos(th), y + (LANE_MM + CREATE_RADIUS_MM) * math.sin(th)
    box = (min(x, ex) - 250, max(x, ex) + 250, min(y, ey) - 250, max(y, ey) + 250)
    return [round(x), round(y), heading], box


def _overlap(a, b, pad: float = 0.0) -> bool:
    return a[0] - pad < b[1] and b[0] - pad < a[1] and a[2] - pad < b[3] and b[2] - pad < a[3]


def _draw(rng: random.Random, n_agvs: int | None, min_agvs: int) -> dict:
    w, h = rng.choice([2400, 2800, 3200, 3600]), rng.choice([2400, 2800, 3200, 3600, 4000, 4400])
    floor = (-w / 2, w / 2, -h / 2, h / 2)
    colours = ["black", "yellow", "red", "blue"]
    n_fill = rng.choice([1, 2, 2])
    fills = [colours] if n_fill == 1 else [colours[:2], colours[2:]]
    kinds = [("storage", "storage"), ("mixer", "mixing")] + [
        (f"fill_{''.join(c[0] for c in cs)}" if n_fill > 1 else "filling", "filling") for cs in fills]
    kinds += [(f"charger{k + 1}", "charging") for k in range(rng.choice([0, 1, 2]))]
    stations, boxes, mouths = [], [], []
    for name, typ in kinds:
        for _ in range(60):
            wall = rng.choice(["west", "east", "south", "north"])
            approach, box = _wall_pose(rng, floor, wall, rng.uniform(20.0, 250.0))
            if all(not _overlap(box, b, 150.0) for b in boxes) and all(
                    math.hypot(approach[0] - m[0], approach[1] - m[1]) > 800 for m in mouths):
                break
        else:
            raise ValueError("no room for the stations")
        st = {"name": name, "type": typ, "approach": approach}
        if typ == "storage":
            st["capacity"] = 6
        if typ == "filling":
            st["colours"] = fills[int(name != kinds[2][0])]
        if typ in _TIMES:
            st["times"] = dict(_TIMES[typ])
        stations.append(st)
        boxes.append(box)
        mouths.append(approach)
    # Obstacles: away from every lane and every station mouth (an AGV must line up there).
    obstacles = []
    for _ in range(rng.choice([0, 1, 1, 2, 3])):
        for _ in range(40):
            ow, oh = rng.uniform(200, 700), rng.uniform(200, 700)
            ox = rng.uniform(floor[0] + 400, floor[1] - 400 - ow)
            oy = rng.uniform(floor[2] + 400, floor[3] - 400 - oh)
            ob = (ox, ox + ow, oy, oy + oh)
            if all(not _overlap(ob, b, 300.0) for b in boxes + [o for o in obstacles]) and all(
                    not _overlap(ob, (m[0], m[0], m[1], m[1]), 700.0) for m in mouths):
                obstacles.append(tuple(round(v) for v in ob))
                break
    n = n_agvs or rng.randint(min_agvs, 4)
    chargers = [s["name"] for s in stations if s["type"] == "charging"]
    spare = n >= 2 and chargers and rng.random() < 0.5
    agvs, taken = [], [tuple(m[:2]) for m in mouths]

    def free_point(min_d: float):
        for _ in range(200):
            p = (rng.uniform(floor[0] + 300, floor[1] - 300), rng.uniform(floor[2] + 300, floor[3] - 300))
            box = (p[0], p[0], p[1], p[1])
            if (all(not _overlap(box, b, 250.0) for b in boxes)
                    and all(not _overlap(box, o, 250.0) for o in obstacles)
                    and all(math.hypot(p[0] - q[0], p[1] - q[1]) > min_d for q in taken)):
                taken.append(p)
                return [round(p[0]), round(p[1]), rng.choice([0, 90, 180, -90])]
        raise ValueError("no room for the AGVs")

    for k in range(n):
        a = {"name": f"agv{k + 1}", "robot_id": k + 1, "model": "create1", "uri": f"sim://agv{k + 1}"}
        if spare and k == n - 1:
            a["start_docked"] = chargers[0]
            a["spare"] = True
        else:
            a["start"] = free_point(SEP_MM + 300)
            if rng.random() < 0.7:
                a["park"] = free_point(SEP_MM + 300)
        agvs.append(a)
    return {"name": "random", "floor": dict(zip(("x_min", "x_max", "y_min", "y_max"), floor)),
            "limits": {"speed_mm_s": 200, "accel_mm_s2": 200, "turn_rate_deg_s": 90, "footprint_mm": 330,
                       "safety_margin_mm": 130},
            "lane_defaults": {"lane_mm": LANE_MM, "tape_offset_mm": 160, "tape_width_mm": 19},
            "stations": stations, "hardening_s": 60,
            "obstacles": [dict(zip(("x_min", "x_max", "y_min", "y_max"), o)) for o in obstacles],
            "agvs": agvs, "camera": "sim", "stations_driver": "sim"}


def plant_yaml(doc: dict, note: str = "") -> str:
    """The drawn plant as a plant file (block style, one station or AGV a line)."""
    head = f"# {note}\n" if note else ""
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)


def random_plant(rng: random.Random, n_agvs: int | None = None, name: str = "random",
                 min_agvs: int = 1) -> tuple[Plant, dict, int]:
    """A plant drawn from `rng` that the planning loader accepts: (plant, its document, the
    draws it took). n_agvs fixes the fleet size (1–4), else it is drawn from min_agvs to 4."""
    for k in range(1, DRAWS + 1):
        try:
            doc = _draw(rng, n_agvs, min_agvs)
        except ValueError:
            continue
        doc["name"] = name
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{name}.yaml"
            path.write_text(plant_yaml(doc))
            try:
                plant = load_plant(path)
            except PlantError:
                continue
        plant.source = None  # the file is gone; messages name the plant instead
        return plant, doc, k
    raise RuntimeError(f"no valid plant in {DRAWS} draws")
